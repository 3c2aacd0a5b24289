// Tests of the FileStorage text checks: well-formed XML passes, malformed XML is rejected
// with what and where, every truncation of a real calibration file is rejected (or, once the
// root element is closed, read exactly), and a seeded fuzz pass over ReadOpenCvMatrix.
#include "whvs/camera/storage_check.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/test_support.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;
using whvs::testing::ExpectError;
using whvs::testing::ReadBytes;
using whvs::testing::TestDir;
using whvs::testing::WriteBytes;

// The message of the whvs::Error that fn throws ("" when it returns).
template <typename Fn>
std::string ErrorOf(Fn fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const fs::path kArcticK = fs::path(WHVS_SHARED_DATA_DIR) / "arctic" / "config" / "intrinsics_00.xml";

TEST(StorageCheck, AcceptsOpenCvAndHandWrittenXml) {
  EXPECT_NO_THROW(CheckXmlWellFormed(ReadBytes(kArcticK), "k.xml"));
  const std::string hand =
      "\xEF\xBB\xBF<?xml version='1.0' encoding=\"UTF-8\"?>\n"
      "<!-- calibration - by hand -->\n<?tool some data?>\n"
      "<opencv_storage>\n"
      "  <note lang = 'en' a=\"x &lt; y &amp;&#65;&#x42;\">fx &gt; 0 &quot;d&apos;</note>\n"
      "  <empty/><empty2 a=\"1\" />\n"
      "  <!-- inside --><K type_id=\"opencv-matrix\"><rows>1</rows><cols>1</cols><dt>d</dt>"
      "<data>1.</data></K\n>\n"
      "</opencv_storage>\n<!-- after -->\n";
  EXPECT_NO_THROW(CheckXmlWellFormed(hand, "hand.xml"));
  EXPECT_EQ(DetectStorageFormat(hand, "hand.xml"), StorageFormat::kXml);
  EXPECT_EQ(DetectStorageFormat("%YAML:1.0\n---\n", "a.yml"), StorageFormat::kYaml);
  EXPECT_EQ(DetectStorageFormat("{ }", "a.json"), StorageFormat::kJson);
}

TEST(StorageCheck, MalformedXmlNamesWhatAndLine) {
  const std::string decl = "<?xml version=\"1.0\"?>\n";
  struct Case {
    std::string text, message;
  };
  const std::vector<Case> cases = {
      {"<?xml version=",
       "f.xml: malformed XML (unexpected end of file in the attributes of <?xml>, line 1)"},
      {"<?xml version=\"1.",
       "f.xml: malformed XML (unexpected end of file in the value of attribute 'version' of <?xml>, line 1)"},
      {"<?x", "f.xml: malformed XML (unexpected end of file inside the declaration <?xml, line 1)"},
      {decl + "<opencv_storage>\n<K type_id=\"opencv-",
       "f.xml: malformed XML (unexpected end of file in the value of attribute 'type_id' of <K>, line 3)"},
      {decl + "<opencv_storage>\n<K>\n<rows>3</rows>\n",
       "f.xml: malformed XML (unexpected end of file inside <K> (opened on line 3), line 5)"},
      {decl + "<a>\n<b>\n</a>", "f.xml: malformed XML (end tag </a> does not match <b> (opened on line 3), line 4)"},
      {decl + "<a x=1/>", "f.xml: malformed XML (the value of attribute 'x' of <a> is not quoted, line 2)"},
      {decl + "<a x=\"1\" x='2'/>", "f.xml: malformed XML (attribute 'x' repeated in the start tag <a>, line 2)"},
      {decl + "<a/><b/>", "f.xml: malformed XML (content after the end of the root element, line 2)"},
      {decl + "text<a/>", "f.xml: malformed XML (text before the root element, line 2)"},
      {decl, "f.xml: malformed XML (no root element (unexpected end of file), line 2)"},
      {decl + "<a>&nbsp;</a>", "f.xml: malformed XML (undefined entity '&nbsp;' in the text of <a>, line 2)"},
      {decl + "<a>&#0;</a>", "f.xml: malformed XML (invalid character reference in the text of <a>, line 2)"},
      {decl + "<a>&amp</a>", "f.xml: malformed XML (entity reference '&amp' in the text of <a> lacks its ';', line 2)"},
      {decl + "<a>" + std::string(1, '\0') + "</a>", "f.xml: malformed XML (invalid character byte 0x00, line 2)"},
      {decl + "<!DOCTYPE a>\n<a/>", "f.xml: malformed XML (a DOCTYPE is not supported, line 2)"},
      {decl + "<a><![CDATA[x]]></a>", "f.xml: malformed XML (CDATA sections are not supported, line 2)"},
      {decl + "<!-- a -- b -->\n<a/>", "f.xml: malformed XML ('--' inside a comment, line 2)"},
      {decl + "<!-- a", "f.xml: malformed XML (unexpected end of file inside a comment (started on line 2), line 2)"},
      {decl + "<a><1/></a>", "f.xml: malformed XML (expected a name in a start tag, found '1', line 2)"},
      {decl + "<a b></a>", "f.xml: malformed XML (attribute 'b' of <a> has no '=' and value, line 2)"},
      {decl + "<a x=\"<\"/>", "f.xml: malformed XML ('<' in the value of attribute 'x' of <a>, line 2)"},
      {"<?xml encoding=\"UTF-8\"?><a/>", "f.xml: malformed XML (the declaration must begin with version=\"...\""},
      {"<?xml version=\"1.0\"?><?xml version=\"1.0\"?><a/>", "f.xml: malformed XML (a second XML declaration"},
      {"<opencv_storage/>", "f.xml: not an OpenCV FileStorage file (expected \"<?xml\", \"%YAML\" or \"{\" at the start)"},
      {"", "f.xml: not an OpenCV FileStorage file (the file is empty)"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(ErrorOf([&] { CheckStorageText(c.text, "f.xml"); }).substr(0, c.message.size()), c.message)
        << "input: " << c.text;
  }
  // Nesting: 64 levels are fine, 65 are not.
  auto nested = [&](int depth) {
    std::string s = decl;
    for (int i = 0; i < depth; ++i) s += "<e>";
    for (int i = 0; i < depth; ++i) s += "</e>";
    return s;
  };
  EXPECT_NO_THROW(CheckXmlWellFormed(nested(kMaxXmlDepth), "f.xml"));
  EXPECT_EQ(ErrorOf([&] { CheckXmlWellFormed(nested(kMaxXmlDepth + 1), "f.xml"); }),
            "f.xml: malformed XML (elements nested deeper than 64 levels, line 2)");
}

TEST(StorageCheck, YamlAndJsonStructure) {
  EXPECT_NO_THROW(CheckStorageText("%YAML:1.0\n---\nK: !!opencv-matrix\n   rows: 1\n   cols: 2\n"
                                   "   dt: d\n   data: [ 1., 2. ] # it's a comment [\nname: \"a [b\"\nq: 'it''s'\n",
                                   "a.yml"));
  EXPECT_NO_THROW(CheckStorageText("{\n  \"K\": { \"data\": [ 1, \"]\\\"\" ] }\n}\n", "a.json"));
  EXPECT_EQ(ErrorOf([] { CheckStorageText("%YAML:1.0", "a.yml"); }),
            "a.yml: malformed YAML (unexpected end of file after the %YAML directive, line 1)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("%YAML:1.0\nK:\n  data: [ 1., 2.,\n  3.", "a.yml"); }),
            "a.yml: malformed YAML (unexpected end of file: '[' opened on line 3 is not closed, line 4)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("%YAML:1.0\nname: \"abc\n", "a.yml"); }),
            "a.yml: malformed YAML (a quoted string is not closed on its line, line 2)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("%YAML:1.0\na: ]\n", "a.yml"); }),
            "a.yml: malformed YAML (unmatched ']', line 2)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("{ \"a\": [1, 2 }", "a.json"); }),
            "a.json: malformed JSON (unmatched '}', line 1)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("{ \"a\": \"x", "a.json"); }),
            "a.json: malformed JSON (unexpected end of file inside a quoted string (started on line 1), line 1)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("{ }\n{ }", "a.json"); }),
            "a.json: malformed JSON (content after the end of the top-level object, line 2)");
  EXPECT_EQ(ErrorOf([] { CheckStorageText("{ \"a\": 1", "a.json"); }),
            "a.json: malformed JSON (unexpected end of file: '{' opened on line 1 is not closed, line 1)");
}

// Every prefix of the arctic intrinsics file: rejected by the checker and by
// ReadOpenCvMatrix (naming the file) until the root element is closed, read exactly after.
TEST(StorageCheck, EveryTruncationOfACalibrationFileIsRejected) {
  const fs::path dir = TestDir();
  const std::string full = ReadBytes(kArcticK);
  const Eigen::MatrixXd K = ReadOpenCvMatrix(kArcticK);
  const size_t root_end = full.find("</opencv_storage>") + std::string("</opencv_storage>").size();
  ASSERT_LT(root_end, full.size() + 1);
  const fs::path file = dir / "intrinsics_00.xml";
  int rejected = 0, read = 0;
  for (size_t n = 0; n <= full.size(); ++n) {
    const std::string prefix = full.substr(0, n);
    WriteBytes(file, prefix);
    if (n < root_end) {
      const std::string check = ErrorOf([&] { CheckStorageText(prefix, file.string()); });
      EXPECT_EQ(check.rfind(file.string() + ": ", 0), 0u) << n << ": " << check;
      const std::string message = ErrorOf([&] { ReadOpenCvMatrix(file); });
      EXPECT_EQ(message, check) << "at " << n << " bytes";
      ++rejected;
    } else {
      EXPECT_EQ(ReadOpenCvMatrix(file), K) << "at " << n << " bytes";
      ++read;
    }
  }
  EXPECT_EQ(rejected, static_cast<int>(root_end));
  EXPECT_EQ(read, static_cast<int>(full.size() - root_end + 1));
}

// YAML and JSON written by WriteOpenCvMatrix, cut at every byte: either the exact matrix
// comes back or a whvs::Error naming the file; any prefix that leaves the data's '[' open is
// rejected by the structure check.
TEST(StorageCheck, EveryTruncationOfYamlAndJsonIsSafe) {
  const fs::path dir = TestDir();
  Eigen::MatrixXd m(2, 3);
  m << 1.5, -2.25, 3.0, 4.0, 1e-300, -7.125e12;
  for (const std::string ext : {".yml", ".json"}) {
    const fs::path source = dir / ("m" + ext);
    WriteOpenCvMatrix(source, "K", m);
    const std::string full = ReadBytes(source);
    const size_t open = full.find('['), close = full.find(']');
    ASSERT_NE(close, std::string::npos);
    const fs::path file = dir / ("cut" + ext);
    int rejected = 0, exact = 0;
    for (size_t n = 0; n <= full.size(); ++n) {
      WriteBytes(file, full.substr(0, n));
      try {
        const Eigen::MatrixXd back = ReadOpenCvMatrix(file);
        EXPECT_EQ(back, m) << ext << " at " << n << " bytes";
        ++exact;
      } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()).rfind(file.string() + ": ", 0), 0u) << e.what();
        ++rejected;
      }
      if (n > open && n <= close) {
        EXPECT_NE(ErrorOf([&] { ReadOpenCvMatrix(file); }).find("is not closed"), std::string::npos)
            << ext << " at " << n << " bytes";
      }
    }
    EXPECT_GE(rejected, static_cast<int>(close));
    EXPECT_GE(exact, 1);
  }
}

// 1..4 random edits of `in`: bit flips, random bytes, truncations, inserted tokens and
// deleted runs.
std::string Mutate(const std::string& in, std::mt19937& rng) {
  static const std::vector<std::string> tokens = {
      "<", ">", "/", "\"", "'", "=", "&", ";", "<!--", "-->", "<?", "?>", "</", "/>", " ", "\n", "<a>", "</a>",
      "e+999", ".Nan", "-", "9999999999", std::string(1, '\0'), "[", "]", "{", "}", ":", ",", "#", "!!", "%YAML",
      "\t", "\\", "- ", "  ", "rows", "data"};
  std::string s = in;
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int e = 0; e < edits && !s.empty(); ++e) {
    const size_t at = rng() % s.size();
    switch (rng() % 5) {
      case 0:
        s[at] = static_cast<char>(s[at] ^ (1 << (rng() % 8)));
        break;
      case 1:
        s[at] = static_cast<char>(rng() % 256);
        break;
      case 2:
        s.resize(at);
        break;
      case 3:
        s.insert(at, tokens[rng() % tokens.size()]);
        break;
      default:
        s.erase(at, 1 + rng() % 8);
        break;
    }
  }
  return s;
}

// Seeded fuzz over ReadOpenCvMatrix: mutations of the arctic XML calibration file and of
// YAML / JSON matrices. Each read returns a matrix or throws whvs::Error naming the file
// (anything else, or a crash, fails), and a good share of the inputs must be rejected.
TEST(StorageCheck, FuzzedMatrixFilesReturnOrThrowError) {
  const fs::path dir = TestDir();
  Eigen::MatrixXd m(3, 3);
  m << 1450.5, 0, 1225.25, 0, 1451.0, 953.125, 0, 0, 1;
  WriteOpenCvMatrix(dir / "base.yml", "K", m);
  WriteOpenCvMatrix(dir / "base.json", "K", m);
  const struct {
    std::string base, ext;
  } inputs[] = {{ReadBytes(kArcticK), ".xml"}, {ReadBytes(dir / "base.yml"), ".yml"},
                {ReadBytes(dir / "base.json"), ".json"}};
  std::mt19937 rng(20240611u);
  const int kRuns = 3000;
  for (const auto& input : inputs) {
    const fs::path file = dir / ("fuzz" + input.ext);
    int rejected = 0, returned = 0;
    for (int run = 0; run < kRuns; ++run) {
      const std::string s = Mutate(input.base, rng);
      WriteBytes(file, s);
      try {
        const Eigen::MatrixXd back = ReadOpenCvMatrix(file);
        EXPECT_GT(back.size(), 0);
        ++returned;
      } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()).rfind(file.string() + ": ", 0), 0u) << e.what();
        ++rejected;
      } catch (const std::exception& e) {
        ADD_FAILURE() << input.ext << " run " << run << ": not a whvs::Error: " << e.what() << "\ninput:\n" << s;
      }
    }
    RecordProperty("rejected" + input.ext, rejected);
    EXPECT_EQ(rejected + returned, kRuns) << input.ext;
    EXPECT_GT(rejected, kRuns / 4) << input.ext;
    EXPECT_GT(returned, 0) << input.ext;
  }
}

}  // namespace
}  // namespace whvs
