// Command-line flags from an OptionTable (core/options.h): each option with a flag becomes a
// CLI11 option or flag with its help line, its --help group and, for values, the default shown.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <type_traits>
#include <vector>

#include "whvs/core/options.h"

namespace whvs::cli {

template <class T>
void AddOptions(CLI::App& app, const OptionTable<T>& table, T& target) {
  for (const Option<T>& o : table.options()) {
    const OptionInfo& info = o.info;
    if (info.flag.empty()) continue;
    CLI::Option* added = nullptr;
    if (o.is_list()) {
      auto set = o.set_list;
      added = app.add_option_function<std::vector<double>>(
          info.flag, [set, &target](const std::vector<double>& v) { set(target, v); }, info.help);
      if (o.list_size > 0) added->expected(o.list_size);
    } else {
      added = std::visit(
          [&](auto* p) -> CLI::Option* {
            using V = std::decay_t<decltype(*p)>;
            if constexpr (std::is_same_v<V, bool>) {
              return app.add_flag(info.flag, *p, info.help);
            } else if constexpr (std::is_unsigned_v<V>) {
              // An unsigned value would take -1 as 2^64 - 1.
              return app.add_option(info.flag, *p, info.help)->capture_default_str()->check(
                  [](const std::string& v) { return v.find('-') == std::string::npos ? "" : "must be >= 0, got " + v; });
            } else {
              return app.add_option(info.flag, *p, info.help)->capture_default_str();
            }
          },
          o.ref(target));
    }
    if (info.hidden) added->group("");
    else if (!info.group.empty()) added->group(info.group);
  }
}

}  // namespace whvs::cli
