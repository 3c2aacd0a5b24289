// One declaration per option. An OptionTable<T> lists the options of an options struct T:
// for each, its key (snake_case: the Python keyword and the key in the run records), its
// command-line flag, its help line and where its value lives in a T. The struct's in-class
// initializers are the defaults; everything else is derived from the table:
//   - the CLI flags (apps/whvs/option_cli.h AddOptions: flag, help, default shown),
//   - the Python keyword arguments (python/src/bindings.cc ApplyKwargs),
//   - the run records (OptionsJson: the resume manifest, the settings in summary.json),
// so a field declared here reaches all of them, and a field left out reaches none (the test of
// each table walks every field of its struct through OptionsJson).
//
// Values: bool, int, (unsigned) long long, int64_t, uint64_t, double, std::string, std::filesystem::path, or a list of
// numbers kept in another form in T (a region as U0 V0 U1 V1, grid extents) through a
// getter and a setter (AddList).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace whvs {

// Where a plain option's value lives.
// (int64_t, uint64_t: seeds and libtorch's sizes; distinct types from long long on LP64.)
using OptionRef = std::variant<bool*, int*, long long*, unsigned long long*, std::int64_t*, std::uint64_t*, double*,
                               std::string*, std::filesystem::path*>;

struct OptionInfo {
  std::string key;            // snake_case; unique within a table
  std::string flag;           // CLI11 names: "--block-size", "--mask,--mask0", "!--no-temporal" (a bool
                              // option turned off by the flag); "" = no command-line flag
  std::string help;           // one line: what it does, unit, allowed values
  std::string group;          // --help section ("" = the command's main options)
  bool recorded = true;       // part of the run records; false for options that cannot change
                              // what a run writes (threads, quiet, overwrite)
  bool hidden = false;        // a test hook: not listed by --help
};

template <class T>
struct Option {
  OptionInfo info;
  std::function<OptionRef(T&)> ref;  // plain options
  // List options: the value as numbers, and back; list_size values on the command line (0: any).
  std::function<std::vector<double>(const T&)> get_list;
  std::function<void(T&, const std::vector<double>&)> set_list;
  int list_size = 0;
  bool is_list() const { return bool(get_list); }
};

template <class T>
class OptionTable {
 public:
  // `field` maps a T to the member the option stands for: [](T& o) -> auto& { return o.x; }
  // (WHVS_FIELD(x) below).
  template <class Field>
  OptionTable& Add(OptionInfo info, Field field) {
    Option<T> o;
    o.info = std::move(info);
    o.ref = [field](T& t) -> OptionRef { return &field(t); };
    options_.push_back(std::move(o));
    return *this;
  }
  OptionTable& AddList(OptionInfo info, int list_size, std::function<std::vector<double>(const T&)> get,
                       std::function<void(T&, const std::vector<double>&)> set) {
    Option<T> o;
    o.info = std::move(info);
    o.get_list = std::move(get);
    o.set_list = std::move(set);
    o.list_size = list_size;
    options_.push_back(std::move(o));
    return *this;
  }
  // The options of a member struct (`member` maps a T to it), keys prefixed by `key_prefix`.
  template <class U, class Member>
  OptionTable& Include(const OptionTable<U>& sub, Member member, const std::string& key_prefix = "") {
    for (const Option<U>& s : sub.options()) {
      Option<T> o;
      o.info = s.info;
      o.info.key = key_prefix + s.info.key;
      o.list_size = s.list_size;
      if (s.is_list()) {
        auto get = s.get_list;
        auto set = s.set_list;
        o.get_list = [get, member](const T& t) { return get(member(const_cast<T&>(t))); };
        o.set_list = [set, member](T& t, const std::vector<double>& v) { set(member(t), v); };
      } else {
        auto ref = s.ref;
        o.ref = [ref, member](T& t) { return ref(member(t)); };
      }
      options_.push_back(std::move(o));
    }
    return *this;
  }
  const std::vector<Option<T>>& options() const { return options_; }
  const Option<T>* Find(const std::string& key) const {
    for (const auto& o : options_)
      if (o.info.key == key) return &o;
    return nullptr;
  }

 private:
  std::vector<Option<T>> options_;
};

#define WHVS_FIELD(member) [](auto& o_) -> auto& { return o_.member; }

// The value of one option as JSON (a path as its string; numbers exactly as stored).
template <class T>
nlohmann::json OptionValueJson(const Option<T>& o, const T& t) {
  if (o.is_list()) return o.get_list(t);
  T& m = const_cast<T&>(t);
  return std::visit(
      [](auto* p) -> nlohmann::json {
        if constexpr (std::is_same_v<std::decay_t<decltype(*p)>, std::filesystem::path>)
          return p->string();
        else
          return *p;
      },
      o.ref(m));
}

// {key: value} of the recorded options of `t` (every option with all = true).
template <class T>
nlohmann::json OptionsJson(const OptionTable<T>& table, const T& t, bool all = false) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& o : table.options())
    if (all || o.info.recorded) j[o.info.key] = OptionValueJson(o, t);
  return j;
}

// The CLI11 long name of an option's flag ("--no-temporal" of "!--no-temporal", "--mask" of
// "--mask,--mask0"), for messages.
inline std::string OptionFlagName(const OptionInfo& info) {
  std::string f = info.flag.substr(0, info.flag.find(','));
  if (!f.empty() && f[0] == '!') f = f.substr(1);
  return f;
}

}  // namespace whvs
