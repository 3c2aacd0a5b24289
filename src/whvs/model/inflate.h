// Raw DEFLATE decoding (RFC 1951: stored, fixed and dynamic Huffman blocks), for checking the
// CRC-32 of the compressed entries of a torch::save zip (weights_file.h): libtorch deflates
// some of its TorchScript code entries. A compact decoder after the structure of zlib's
// puff.c; speed is not a concern (those entries are a few kB).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace whvs::model {

// Decodes the raw DEFLATE stream `data` (n bytes), whose decoded size must be `size`, into
// *out. Returns false with the reason in *why when the stream is invalid, ends early, or
// decodes to another size.
bool Inflate(const void* data, size_t n, size_t size, std::string* out, std::string* why);

}  // namespace whvs::model
