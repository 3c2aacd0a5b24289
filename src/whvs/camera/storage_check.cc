// Well-formedness checks of OpenCV FileStorage text (see storage_check.h).
#include "whvs/camera/storage_check.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <set>
#include <vector>

#include "whvs/core/error.h"

namespace whvs {
namespace {

constexpr char kBom[] = "\xEF\xBB\xBF";

size_t SkipBom(const std::string& text) { return text.compare(0, 3, kBom) == 0 ? 3 : 0; }

// 1-based line of byte `pos`.
size_t LineOf(const std::string& text, size_t pos) {
  pos = std::min(pos, text.size());
  return 1 + static_cast<size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}

// A byte that may appear in the text at all: not NUL, not a control character other than
// tab, line feed and carriage return. Bytes >= 0x80 (UTF-8) are allowed.
bool AllowedByte(unsigned char c) { return c >= 0x20 || c == '\t' || c == '\n' || c == '\r'; }

std::string Printable(unsigned char c) {
  static const char* hex = "0123456789ABCDEF";
  if (c >= 0x20 && c < 0x7F) return std::string("'") + static_cast<char>(c) + "'";
  return std::string("byte 0x") + hex[c >> 4] + hex[c & 15];
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

bool IsNameStart(unsigned char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_' || c == ':' || c >= 0x80;
}
bool IsNameChar(unsigned char c) {
  return IsNameStart(c) || (c >= '0' && c <= '9') || c == '-' || c == '.';
}

// A recursive-descent-free XML checker: elements are tracked on an explicit stack.
class XmlChecker {
 public:
  XmlChecker(const std::string& text, const std::string& file) : t_(text), file_(file) {}

  void Run() {
    pos_ = SkipBom(t_);
    CheckBytes();
    Declaration();
    Misc("before the root element");
    if (AtEnd()) Fail(pos_, "no root element (unexpected end of file)");
    if (!LookingAt("<") || LookingAt("</")) Fail(pos_, "expected the root element, found " + Here());
    Content();
    Misc("after the root element");
    if (!AtEnd()) Fail(pos_, "content after the end of the root element");
  }

 private:
  [[noreturn]] void Fail(size_t pos, const std::string& what) const {
    WHVS_THROW(file_, ": malformed XML (", what, ", line ", LineOf(t_, pos), ")");
  }
  [[noreturn]] void Truncated(const std::string& inside) const {
    Fail(t_.size(), "unexpected end of file " + inside);
  }

  bool AtEnd() const { return pos_ >= t_.size(); }
  bool LookingAt(const char* s) const { return t_.compare(pos_, std::char_traits<char>::length(s), s) == 0; }
  unsigned char Peek() const { return static_cast<unsigned char>(t_[pos_]); }
  std::string Here() const { return AtEnd() ? "the end of the file" : Printable(Peek()); }

  void CheckBytes() const {
    for (size_t i = 0; i < t_.size(); ++i) {
      if (!AllowedByte(static_cast<unsigned char>(t_[i]))) {
        Fail(i, "invalid character " + Printable(static_cast<unsigned char>(t_[i])));
      }
    }
  }

  // Skips white space; returns whether there was any.
  bool Spaces() {
    const size_t begin = pos_;
    while (!AtEnd() && IsSpace(t_[pos_])) ++pos_;
    return pos_ > begin;
  }

  std::string Name(const std::string& inside) {
    if (AtEnd()) Truncated(inside);
    if (!IsNameStart(Peek())) Fail(pos_, "expected a name " + inside + ", found " + Here());
    const size_t begin = pos_;
    while (!AtEnd() && IsNameChar(Peek())) ++pos_;
    if (AtEnd()) Truncated(inside);
    return t_.substr(begin, pos_ - begin);
  }

  // "&lt;", "&#60;", "&#x3C;" ...; pos_ is at '&'.
  void Reference(const std::string& inside) {
    const size_t begin = pos_;
    ++pos_;
    if (AtEnd()) Truncated("in an entity reference " + inside);
    if (Peek() == '#') {
      ++pos_;
      bool hex = false;
      if (!AtEnd() && Peek() == 'x') {
        hex = true;
        ++pos_;
      }
      uint32_t value = 0;
      size_t digits = 0;
      while (!AtEnd() && Peek() != ';') {
        const unsigned char c = Peek();
        int d = -1;
        if (c >= '0' && c <= '9') d = c - '0';
        else if (hex && c >= 'a' && c <= 'f') d = c - 'a' + 10;
        else if (hex && c >= 'A' && c <= 'F') d = c - 'A' + 10;
        if (d < 0) Fail(pos_, "invalid character reference " + inside);
        if (value <= 0x10FFFF) value = value * (hex ? 16 : 10) + static_cast<uint32_t>(d);
        ++digits;
        ++pos_;
      }
      if (AtEnd()) Truncated("in a character reference " + inside);
      const bool valid_char = value == 0x9 || value == 0xA || value == 0xD ||
                              (value >= 0x20 && value <= 0xD7FF) ||
                              (value >= 0xE000 && value <= 0xFFFD) ||
                              (value >= 0x10000 && value <= 0x10FFFF);
      if (digits == 0 || !valid_char) Fail(begin, "invalid character reference " + inside);
      ++pos_;  // ';'
      return;
    }
    const std::string name = Name("in an entity reference " + inside);
    if (Peek() != ';') Fail(pos_, "entity reference '&" + name + "' " + inside + " lacks its ';'");
    ++pos_;
    static const std::set<std::string> predefined = {"lt", "gt", "amp", "apos", "quot"};
    if (!predefined.count(name)) Fail(begin, "undefined entity '&" + name + ";' " + inside);
  }

  // name="value" or name='value'; pos_ is at the name.
  std::string Attribute(const std::string& element) {
    const std::string inside = "in the attributes of <" + element + ">";
    const std::string name = Name(inside);
    Spaces();
    if (AtEnd()) Truncated(inside);
    if (Peek() != '=') Fail(pos_, "attribute '" + name + "' of <" + element + "> has no '=' and value");
    ++pos_;
    Spaces();
    if (AtEnd()) Truncated(inside);
    const char quote = t_[pos_];
    if (quote != '"' && quote != '\'')
      Fail(pos_, "the value of attribute '" + name + "' of <" + element + "> is not quoted");
    ++pos_;
    const std::string value_inside = "in the value of attribute '" + name + "' of <" + element + ">";
    const size_t value_begin = pos_;
    for (;;) {
      if (AtEnd()) Truncated(value_inside);
      const char c = t_[pos_];
      if (c == quote) break;
      if (c == '<') Fail(pos_, "'<' " + value_inside);
      if (c == '&') {
        Reference(value_inside);
      } else {
        ++pos_;
      }
    }
    const std::string value = t_.substr(value_begin, pos_ - value_begin);
    ++pos_;  // closing quote
    return name + "=" + value;
  }

  // <?xml version="1.0" ...?> at the very start (after a byte-order mark).
  void Declaration() {
    if (!LookingAt("<?xml")) Fail(pos_, "the file does not start with the declaration <?xml version=\"...\"?>");
    pos_ += 5;
    const std::string inside = "inside the declaration <?xml ...?>";
    if (AtEnd()) Truncated(inside);
    if (!IsSpace(t_[pos_])) Fail(pos_, "expected white space after '<?xml'");
    bool first = true;
    std::set<std::string> seen;
    for (;;) {
      const bool space = Spaces();
      if (AtEnd()) Truncated(inside);
      if (LookingAt("?>")) break;
      if (!space) Fail(pos_, "expected white space between the attributes of the declaration");
      const std::string nv = Attribute("?xml");
      const std::string name = nv.substr(0, nv.find('='));
      if (first && name != "version") Fail(pos_, "the declaration must begin with version=\"...\"");
      if (name != "version" && name != "encoding" && name != "standalone")
        Fail(pos_, "unknown attribute '" + name + "' in the declaration");
      if (!seen.insert(name).second) Fail(pos_, "attribute '" + name + "' repeated in the declaration");
      first = false;
    }
    if (first) Fail(pos_, "the declaration has no version=\"...\"");
    pos_ += 2;
  }

  // <!-- ... -->; pos_ is at "<!--".
  void Comment() {
    const size_t begin = pos_;
    pos_ += 4;
    for (;;) {
      if (pos_ + 1 >= t_.size()) {
        pos_ = t_.size();
        Truncated("inside a comment (started on line " + std::to_string(LineOf(t_, begin)) + ")");
      }
      if (t_[pos_] == '-' && t_[pos_ + 1] == '-') {
        if (pos_ + 2 >= t_.size()) Truncated("inside a comment");
        if (t_[pos_ + 2] != '>') Fail(pos_, "'--' inside a comment");
        pos_ += 3;
        return;
      }
      ++pos_;
    }
  }

  // <?target ...?>; pos_ is at "<?".
  void ProcessingInstruction() {
    pos_ += 2;
    const std::string inside = "inside a processing instruction";
    const std::string target = Name(inside);
    std::string lower = target;
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
    if (lower == "xml") Fail(pos_, "a second XML declaration");
    if (!LookingAt("?>") && !IsSpace(t_[pos_])) Fail(pos_, "invalid processing instruction target");
    const size_t end = t_.find("?>", pos_);
    if (end == std::string::npos) Truncated(inside);
    pos_ = end + 2;
  }

  // Markup that is not an element: comments and processing instructions are skipped;
  // DOCTYPE, CDATA and other declarations are rejected. Returns false when pos_ is not at
  // such markup.
  bool OtherMarkup() {
    if (LookingAt("<!--")) {
      Comment();
      return true;
    }
    if (LookingAt("<?")) {
      ProcessingInstruction();
      return true;
    }
    if (LookingAt("<![CDATA[")) Fail(pos_, "CDATA sections are not supported");
    if (LookingAt("<!DOCTYPE")) Fail(pos_, "a DOCTYPE is not supported");
    if (LookingAt("<!")) {
      if (pos_ + 2 >= t_.size()) Truncated("in markup '<!'");
      Fail(pos_, "invalid markup '<!'");
    }
    return false;
  }

  // White space, comments and processing instructions outside the root element.
  void Misc(const std::string& where) {
    for (;;) {
      Spaces();
      if (AtEnd()) return;
      if (Peek() != '<') Fail(pos_, "text " + where);
      if (!OtherMarkup()) return;
    }
  }

  // A start tag; pos_ is at '<'. Returns true for an empty-element tag (<a/>).
  bool StartTag(std::string* name) {
    ++pos_;
    *name = Name("in a start tag");
    const std::string inside = "in the start tag <" + *name + ">";
    std::set<std::string> seen;
    for (;;) {
      const bool space = Spaces();
      if (AtEnd()) Truncated(inside);
      if (Peek() == '>') {
        ++pos_;
        return false;
      }
      if (Peek() == '/') {
        ++pos_;
        if (AtEnd()) Truncated(inside);
        if (Peek() != '>') Fail(pos_, "expected '>' after '/' " + inside);
        ++pos_;
        return true;
      }
      if (!space) Fail(pos_, "expected white space, '>' or '/>' " + inside + ", found " + Here());
      const std::string nv = Attribute(*name);
      const std::string attr = nv.substr(0, nv.find('='));
      if (!seen.insert(attr).second) Fail(pos_, "attribute '" + attr + "' repeated " + inside);
    }
  }

  // The root element and everything inside it.
  void Content() {
    std::vector<std::pair<std::string, size_t>> open;  // element names, line of their start
    std::string name;
    const size_t root_at = pos_;
    if (!StartTag(&name)) open.emplace_back(name, LineOf(t_, root_at));
    while (!open.empty()) {
      if (AtEnd()) {
        Truncated("inside <" + open.back().first + "> (opened on line " + std::to_string(open.back().second) + ")");
      }
      const char c = t_[pos_];
      if (c == '&') {
        Reference("in the text of <" + open.back().first + ">");
        continue;
      }
      if (c != '<') {
        ++pos_;
        continue;
      }
      if (LookingAt("</")) {
        pos_ += 2;
        const std::string end_name = Name("in an end tag");
        Spaces();
        if (AtEnd()) Truncated("in the end tag </" + end_name + ">");
        if (Peek() != '>') Fail(pos_, "expected '>' in the end tag </" + end_name + ">, found " + Here());
        ++pos_;
        if (end_name != open.back().first) {
          Fail(pos_, "end tag </" + end_name + "> does not match <" + open.back().first + "> (opened on line " +
                         std::to_string(open.back().second) + ")");
        }
        open.pop_back();
        continue;
      }
      if (OtherMarkup()) continue;
      if (pos_ + 1 >= t_.size()) Truncated("in a tag inside <" + open.back().first + ">");
      if (static_cast<int>(open.size()) >= kMaxXmlDepth)
        Fail(pos_, "elements nested deeper than " + std::to_string(kMaxXmlDepth) + " levels");
      const size_t at = pos_;
      if (!StartTag(&name)) open.emplace_back(name, LineOf(t_, at));
    }
  }

  const std::string& t_;
  const std::string& file_;
  size_t pos_ = 0;
};

// Bracket / quote structure of YAML or JSON text.
void CheckFlowStructure(const std::string& t, StorageFormat format, const std::string& file) {
  const bool json = format == StorageFormat::kJson;
  const char* lang = json ? "JSON" : "YAML";
  auto fail = [&](size_t pos, const std::string& what) {
    WHVS_THROW(file, ": malformed ", lang, " (", what, ", line ", LineOf(t, pos), ")");
  };
  std::vector<std::pair<char, size_t>> open;  // '[' or '{', position
  bool closed_top = false;                    // JSON: the top-level object has ended
  size_t i = SkipBom(t);
  for (; i < t.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(t[i]);
    if (!AllowedByte(c)) fail(i, "invalid character " + Printable(c));
    if (closed_top && !IsSpace(static_cast<char>(c))) fail(i, "content after the end of the top-level object");
    if (!json && c == '#' && (i == 0 || IsSpace(t[i - 1]))) {  // a YAML comment: to the end of the line
      while (i + 1 < t.size() && t[i + 1] != '\n') {
        ++i;
        if (!AllowedByte(static_cast<unsigned char>(t[i])))
          fail(i, "invalid character " + Printable(static_cast<unsigned char>(t[i])));
      }
      continue;
    }
    // YAML: a key must not be empty (a line starting with ':' outside brackets).
    if (!json && c == ':' && open.empty() && (i + 1 == t.size() || IsSpace(t[i + 1]))) {
      size_t k = i;
      while (k > 0 && (t[k - 1] == ' ' || t[k - 1] == '-')) --k;
      if (k == 0 || t[k - 1] == '\n' || t[k - 1] == '\r') fail(i, "an empty key");
    }
    // A quoted string: anywhere in JSON; in YAML only where a scalar starts.
    const bool starts_scalar =
        json || i == 0 || IsSpace(t[i - 1]) || t[i - 1] == '[' || t[i - 1] == '{' || t[i - 1] == ',';
    if ((c == '"' || (!json && c == '\'')) && starts_scalar) {
      const size_t begin = i;
      for (++i;; ++i) {
        if (i >= t.size()) fail(t.size(), "unexpected end of file inside a quoted string (started on line " +
                                              std::to_string(LineOf(t, begin)) + ")");
        const unsigned char s = static_cast<unsigned char>(t[i]);
        if (!AllowedByte(s)) fail(i, "invalid character " + Printable(s));
        if (s == '\n' || s == '\r') fail(begin, "a quoted string is not closed on its line");
        if (c == '"' && s == '\\') {
          ++i;  // the escaped character
          if (i >= t.size()) fail(t.size(), "unexpected end of file inside a quoted string");
          continue;
        }
        if (s == c) {
          if (c == '\'' && i + 1 < t.size() && t[i + 1] == '\'') {  // '' inside '...'
            ++i;
            continue;
          }
          break;
        }
      }
      continue;
    }
    if (c == '[' || c == '{') {
      if (open.size() >= static_cast<size_t>(kMaxXmlDepth))
        fail(i, "brackets nested deeper than " + std::to_string(kMaxXmlDepth) + " levels");
      open.emplace_back(static_cast<char>(c), i);
    } else if (c == ']' || c == '}') {
      const char want = c == ']' ? '[' : '{';
      if (open.empty() || open.back().first != want) fail(i, std::string("unmatched '") + static_cast<char>(c) + "'");
      open.pop_back();
      if (json && open.empty()) closed_top = true;
    }
  }
  if (!open.empty()) {
    fail(t.size(), std::string("unexpected end of file: '") + open.back().first + "' opened on line " +
                       std::to_string(LineOf(t, open.back().second)) + " is not closed");
  }
  if (json && !closed_top) fail(t.size(), "unexpected end of file: no top-level object");
}

}  // namespace

StorageFormat DetectStorageFormat(const std::string& text, const std::string& file) {
  WHVS_CHECK(!text.empty(), file, ": not an OpenCV FileStorage file (the file is empty)");
  const size_t at = SkipBom(text);
  if (text.compare(at, 5, "<?xml") == 0) return StorageFormat::kXml;
  if (text.compare(at, 5, "%YAML") == 0) return StorageFormat::kYaml;
  if (text.compare(at, 1, "{") == 0) return StorageFormat::kJson;
  // A truncated declaration ("<?x") or signature still names what it was meant to be.
  const std::string head = text.substr(at);
  if (!head.empty() && (std::string("<?xml").compare(0, head.size(), head) == 0)) {
    WHVS_THROW(file, ": malformed XML (unexpected end of file inside the declaration <?xml, line 1)");
  }
  WHVS_THROW(file, ": not an OpenCV FileStorage file (expected \"<?xml\", \"%YAML\" or \"{\" at the start)");
}

void CheckXmlWellFormed(const std::string& text, const std::string& file) {
  XmlChecker(text, file).Run();
}

void CheckYamlOrJsonStructure(const std::string& text, StorageFormat format, const std::string& file) {
  WHVS_CHECK(format != StorageFormat::kXml, file, ": CheckYamlOrJsonStructure: not for XML");
  if (format == StorageFormat::kYaml) {
    // The directive line, then at least one more line.
    const size_t at = SkipBom(text);
    const size_t eol = text.find('\n', at);
    WHVS_CHECK(eol != std::string::npos && eol + 1 < text.size(), file,
               ": malformed YAML (unexpected end of file after the %YAML directive, line 1)");
  }
  CheckFlowStructure(text, format, file);
}

void CheckStorageText(const std::string& text, const std::string& file) {
  const StorageFormat format = DetectStorageFormat(text, file);
  if (format == StorageFormat::kXml) {
    CheckXmlWellFormed(text, file);
  } else {
    CheckYamlOrJsonStructure(text, format, file);
  }
}

}  // namespace whvs
