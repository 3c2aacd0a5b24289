// GoogleTest checks of an OptionTable (core/options.h; header-only, include from *_test.cc
// only): every option reaches the records, and the table has one option per field of its struct.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "whvs/core/options.h"

namespace whvs {

// Sets option `o` of `t` to a value other than its current one: a bool flipped, a number + 1,
// a string or path with "_changed" appended, a list with its first value + 1 (an empty list
// to list_size values, or one, of 0.5).
template <class T>
void ChangeOption(const Option<T>& o, T& t) {
  if (o.is_list()) {
    std::vector<double> v = o.get_list(t);
    if (v.empty()) v.assign(o.list_size > 0 ? size_t(o.list_size) : size_t(1), 0.5);
    else v[0] += 1;
    o.set_list(t, v);
    return;
  }
  std::visit(
      [](auto* p) {
        using V = std::decay_t<decltype(*p)>;
        if constexpr (std::is_same_v<V, bool>) *p = !*p;
        else if constexpr (std::is_same_v<V, std::string> || std::is_same_v<V, std::filesystem::path>) *p += "_changed";
        else *p = *p + 1;
      },
      o.ref(t));
}

// For every option of `table`: changed from its value in `defaults`, OptionsJson (all options)
// differs from that of `defaults` in that option's key and in no other.
template <class T>
void ExpectEachOptionChangesItsKeyAlone(const OptionTable<T>& table, const T& defaults = T()) {
  const nlohmann::json before = OptionsJson(table, defaults, /*all=*/true);
  for (const Option<T>& o : table.options()) {
    T changed = defaults;
    ChangeOption(o, changed);
    const nlohmann::json after = OptionsJson(table, changed, /*all=*/true);
    std::vector<std::string> differing;
    for (const auto& [key, value] : before.items())
      if (after.at(key) != value) differing.push_back(key);
    EXPECT_EQ(differing, std::vector<std::string>{o.info.key}) << "changing " << o.info.key;
  }
}

// The table's keys are unique and exactly `keys` (the hand list of the struct's fields, each by
// the key that stands for it).
template <class T>
void ExpectKeys(const OptionTable<T>& table, const std::set<std::string>& keys) {
  std::set<std::string> have;
  for (const Option<T>& o : table.options()) EXPECT_TRUE(have.insert(o.info.key).second) << "twice: " << o.info.key;
  for (const std::string& k : keys) EXPECT_TRUE(have.count(k)) << "no option for field " << k;
  for (const std::string& k : have) EXPECT_TRUE(keys.count(k)) << "not in the field list: " << k;
}

// Every option has a help line, and a flag given to at most one option.
template <class T>
void ExpectHelpAndDistinctFlags(const OptionTable<T>& table) {
  std::set<std::string> flags;
  for (const Option<T>& o : table.options()) {
    EXPECT_FALSE(o.info.help.empty()) << o.info.key;
    if (!o.info.flag.empty()) EXPECT_TRUE(flags.insert(OptionFlagName(o.info)).second) << o.info.flag;
  }
}

}  // namespace whvs
