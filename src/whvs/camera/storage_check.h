// Checks of OpenCV FileStorage text (XML, YAML, JSON) before it reaches cv::FileStorage.
//
// OpenCV's parsers read past the end of their buffer on some malformed input (an XML file
// cut inside the declaration or an attribute crashes the process), so every calibration
// file is validated here first and only then parsed. The checks are deliberately strict:
// OpenCV writes a small subset of each language, and anything outside it is an error
// naming the file rather than a guess.
#pragma once

#include <string>

namespace whvs {

// The format OpenCV would pick for these bytes: it looks at the first bytes (after an
// optional UTF-8 byte-order mark), "<?xml" -> XML, "%YAML" -> YAML, "{" -> JSON.
enum class StorageFormat { kXml, kYaml, kJson };

// Returns the format of `text`, or throws whvs::Error
// "FILE: not an OpenCV FileStorage file (...)" when it is empty or starts otherwise.
StorageFormat DetectStorageFormat(const std::string& text, const std::string& file);

// Well-formedness of an XML document (the subset OpenCV reads and writes): the declaration
// (<?xml version="..." ...?>), comments, processing instructions, exactly one root element,
// elements with matching start and end tags, attributes with quoted values, character
// data with the predefined and numeric entity references. DOCTYPE and CDATA sections are
// rejected, as are control characters and nesting deeper than kMaxXmlDepth. Throws
// whvs::Error "FILE: malformed XML (WHAT, line L)".
inline constexpr int kMaxXmlDepth = 64;
void CheckXmlWellFormed(const std::string& text, const std::string& file);

// A structural check of YAML / JSON text: no NUL or other control characters (but tab,
// CR, LF), quoted strings closed on their line (YAML) or before the end (JSON), brackets
// and braces balanced and closed; for JSON, exactly one top-level object and nothing after
// it. Throws whvs::Error "FILE: malformed YAML|JSON (WHAT, line L)". Not a full parser:
// it rejects what would make OpenCV read past the end of the text (a truncated file).
void CheckYamlOrJsonStructure(const std::string& text, StorageFormat format,
                              const std::string& file);

// DetectStorageFormat, then the check for that format.
void CheckStorageText(const std::string& text, const std::string& file);

}  // namespace whvs
