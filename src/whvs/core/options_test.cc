#include "whvs/core/options.h"

#include <gtest/gtest.h>

namespace whvs {
namespace {

struct Inner {
  int n = 3;
  std::filesystem::path file = "a.txt";
};

struct Outer {
  bool flag = true;
  double x = 0.25;
  std::string name = "sgbm";
  long long seed = 7;
  Inner inner;
  double lo = 1, hi = 2;  // kept as a list [lo, hi]
  int threads = 0;
};

OptionTable<Inner> InnerTable() {
  OptionTable<Inner> t;
  t.Add({"n", "--n", "a count"}, WHVS_FIELD(n)).Add({"file", "--file", "a file"}, WHVS_FIELD(file));
  return t;
}

OptionTable<Outer> OuterTable() {
  OptionTable<Outer> t;
  t.Add({"flag", "!--no-flag", "on unless --no-flag"}, WHVS_FIELD(flag))
      .Add({"x", "--x", "a value"}, WHVS_FIELD(x))
      .Add({"name", "--name", "a name"}, WHVS_FIELD(name))
      .Add({"seed", "--seed", "a seed"}, WHVS_FIELD(seed))
      .Include(InnerTable(), WHVS_FIELD(inner), "inner_")
      .AddList({"range", "--range", "LO HI"}, 2, [](const Outer& o) { return std::vector<double>{o.lo, o.hi}; },
               [](Outer& o, const std::vector<double>& v) { o.lo = v.at(0), o.hi = v.at(1); })
      .Add({"threads", "--threads", "worker threads", "", /*recorded=*/false}, WHVS_FIELD(threads));
  return t;
}

TEST(OptionTable, RecordsEveryRecordedFieldWithItsValue) {
  const OptionTable<Outer> table = OuterTable();
  Outer o;
  o.inner.n = 5;
  o.hi = 9;
  const nlohmann::json j = OptionsJson(table, o);
  EXPECT_EQ(j.size(), 7u);  // threads is not recorded
  EXPECT_EQ(j.at("flag"), true);
  EXPECT_EQ(j.at("x"), 0.25);
  EXPECT_EQ(j.at("name"), "sgbm");
  EXPECT_EQ(j.at("seed"), 7);
  EXPECT_EQ(j.at("inner_n"), 5);
  EXPECT_EQ(j.at("inner_file"), "a.txt");
  EXPECT_EQ(j.at("range"), (nlohmann::json{1.0, 9.0}));
  EXPECT_FALSE(j.contains("threads"));
  EXPECT_EQ(OptionsJson(table, o, /*all=*/true).at("threads"), 0);
}

TEST(OptionTable, WritesThroughTheDeclaredMember) {
  const OptionTable<Outer> table = OuterTable();
  Outer o;
  *std::get<int*>(table.Find("inner_n")->ref(o)) = 11;
  table.Find("range")->set_list(o, {-1, 4});
  EXPECT_EQ(o.inner.n, 11);
  EXPECT_EQ(o.lo, -1);
  EXPECT_EQ(o.hi, 4);
  EXPECT_EQ(table.Find("missing"), nullptr);
  EXPECT_EQ(OptionFlagName(table.Find("flag")->info), "--no-flag");
}

}  // namespace
}  // namespace whvs
