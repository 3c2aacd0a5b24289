// The VTK writer: a small structured grid written, then parsed back by Python's XML parser
// (/usr/bin/python3, xml.etree): the structure ParaView needs (VTKFile/StructuredGrid/Piece,
// extents, Points, PointData arrays with their component counts) and the numbers, equal to
// float precision.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

#include "whvs/core/fs.h"
#include "whvs/core/test_support.h"
#include "whvs/io/vtk.h"

namespace whvs {
namespace {

TEST(Vtk, StructuredGridAndCollectionParseBack) {
  const auto dir = testing::TestDir();
  const int nx = 4, ny = 3, nz = 2;
  std::vector<float> pts, vel, valid;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        pts.insert(pts.end(), {0.25f * i, 0.5f * j, -1.0f * k});
        vel.insert(vel.end(), {0.1f * i + 1e-3f, -0.2f * j, float(M_PI) * k});
        valid.push_back((i + j) % 2 ? 1.f : 0.f);
      }
  vel[5] = NAN;  // point data are binary: NaN comes back as NaN
  WriteVtsStructuredGrid(dir / "f0.vts", nx, ny, nz, pts, {{"velocity", 3, vel}, {"valid", 1, valid}});
  WritePvd(dir / "s.pvd", {{0.0, "f0.vts"}, {0.25, "f0.vts"}});
  EXPECT_FALSE(std::filesystem::exists(TemporaryPathFor(dir / "f0.vts")));
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "/usr/bin/python3 not available";
  const std::string script = R"PY(
import base64, struct, sys, xml.etree.ElementTree as ET
d = sys.argv[1]
def binary(text):  # format="binary": base64(UInt32 byte count) + base64(Float32 values)
    t = text.strip(); n = struct.unpack("<I", base64.b64decode(t[:8]))[0]
    return list(struct.unpack("<%df" % (n // 4), base64.b64decode(t[8:])))
r = ET.parse(d + "/f0.vts").getroot()
assert r.tag == "VTKFile" and r.get("type") == "StructuredGrid", r.tag
g = r.find("StructuredGrid"); p = g.find("Piece")
assert g.get("WholeExtent") == "0 3 0 2 0 1" == p.get("Extent")
pts = [float(x) for x in p.find("Points/DataArray").text.split()]
assert all(a.get("format") == "binary" for a in p.find("PointData"))
arrs = {a.get("Name"): (int(a.get("NumberOfComponents")), binary(a.text)) for a in p.find("PointData")}
assert len(pts) == 3 * 24 and arrs["velocity"][0] == 3 and len(arrs["velocity"][1]) == 72 and len(arrs["valid"][1]) == 24
c = ET.parse(d + "/s.pvd").getroot()
ts = [float(e.get("timestep")) for e in c.find("Collection")]
assert c.get("type") == "Collection" and ts == [0.0, 0.25]
with open(d + "/back.txt", "w") as f:
    f.write(" ".join("-9e99" if v != v else repr(v) for v in pts + arrs["velocity"][1]))  # NaN -> -9e99
)PY";
  std::ofstream(dir / "check.py") << script;
  const std::string cmd = "/usr/bin/python3 " + (dir / "check.py").string() + " " + dir.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(dir / "back.txt");
  std::vector<double> back;
  for (double v; in >> v;) back.push_back(v);
  ASSERT_EQ(back.size(), pts.size() + vel.size());
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(float(back[i]), pts[i]);
  for (size_t i = 0; i < vel.size(); ++i) {
    if (std::isnan(vel[i])) EXPECT_EQ(back[pts.size() + i], -9e99) << i;
    else EXPECT_EQ(float(back[pts.size() + i]), vel[i]) << i;
  }
}

TEST(Vtk, SizeMismatchIsAnError) {
  const auto dir = testing::TestDir();
  testing::ExpectError([&] { WriteVtsStructuredGrid(dir / "x.vts", 2, 2, 1, std::vector<float>(12), {{"w", 1, {1, 2}}}); },
                       {"x.vts", "'w'", "expected 4"});
  EXPECT_FALSE(std::filesystem::exists(dir / "x.vts"));
}

}  // namespace
}  // namespace whvs
