#include "whvs/model/inflate.h"

#include <stdexcept>

namespace whvs::model {

namespace {

constexpr int kMaxBits = 15;       // longest code
constexpr int kMaxLengthCodes = 286, kMaxDistanceCodes = 30, kFixedLengthCodes = 288;

struct Invalid : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Canonical Huffman code: count[len] codes of each length, symbol[] ordered by code.
struct Huffman {
  short count[kMaxBits + 1];
  short symbol[kFixedLengthCodes];
};

class Decoder {
 public:
  Decoder(const uint8_t* in, size_t n, size_t size, std::string* out) : in_(in), n_(n), size_(size), out_(out) {}

  void Run() {
    int last;
    do {
      last = Bits(1);
      switch (Bits(2)) {
        case 0: Stored(); break;
        case 1: Fixed(); break;
        case 2: Dynamic(); break;
        default: throw Invalid("a block of the reserved type 3");
      }
    } while (!last);
    if (out_->size() != size_) throw Invalid("decodes to " + std::to_string(out_->size()) + " bytes, not " +
                                             std::to_string(size_));
  }

 private:
  int Bits(int need) {
    uint64_t v = bitbuf_;
    while (bitcnt_ < need) {
      if (pos_ == n_) throw Invalid("the compressed data end early");
      v |= uint64_t(in_[pos_++]) << bitcnt_;
      bitcnt_ += 8;
    }
    bitbuf_ = v >> need;
    bitcnt_ -= need;
    return static_cast<int>(v & ((uint64_t(1) << need) - 1));
  }

  void Put(char c) {
    if (out_->size() >= size_) throw Invalid("decodes to more than " + std::to_string(size_) + " bytes");
    out_->push_back(c);
  }

  void Stored() {
    bitbuf_ = 0;
    bitcnt_ = 0;
    if (n_ - pos_ < 4) throw Invalid("a stored block's header ends early");
    const unsigned len = in_[pos_] | in_[pos_ + 1] << 8, nlen = in_[pos_ + 2] | in_[pos_ + 3] << 8;
    pos_ += 4;
    if (len != (~nlen & 0xFFFF)) throw Invalid("a stored block's length and its complement disagree");
    if (n_ - pos_ < len) throw Invalid("a stored block ends early");
    for (unsigned i = 0; i < len; ++i) Put(static_cast<char>(in_[pos_ + i]));
    pos_ += len;
  }

  int Decode(const Huffman& h) {
    int code = 0, first = 0, index = 0;
    for (int len = 1; len <= kMaxBits; ++len) {
      code |= Bits(1);
      const int count = h.count[len];
      if (code - count < first) return h.symbol[index + (code - first)];
      index += count;
      first += count;
      first <<= 1;
      code <<= 1;
    }
    throw Invalid("a Huffman code that is not in its table");
  }

  // Builds h from the code lengths; returns 0 for a complete code, > 0 for an incomplete one,
  // < 0 for an over-subscribed one.
  static int Construct(Huffman& h, const short* length, int n) {
    for (int len = 0; len <= kMaxBits; ++len) h.count[len] = 0;
    for (int s = 0; s < n; ++s) h.count[length[s]]++;
    if (h.count[0] == n) return 0;
    int left = 1;
    for (int len = 1; len <= kMaxBits; ++len) {
      left <<= 1;
      left -= h.count[len];
      if (left < 0) return left;
    }
    short offs[kMaxBits + 1];
    offs[1] = 0;
    for (int len = 1; len < kMaxBits; ++len) offs[len + 1] = static_cast<short>(offs[len] + h.count[len]);
    for (int s = 0; s < n; ++s)
      if (length[s] != 0) h.symbol[offs[length[s]]++] = static_cast<short>(s);
    return left;
  }

  void Codes(const Huffman& lencode, const Huffman& distcode) {
    static const short kLengthBase[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                          31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
    static const short kLengthExtra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                           2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    static const short kDistBase[30] = {1,   2,   3,   4,   5,   7,    9,    13,   17,   25,   33,   49,   65,    97,    129,
                                        193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
    static const short kDistExtra[30] = {0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6,
                                         6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
    for (;;) {
      int symbol = Decode(lencode);
      if (symbol < 256) {
        Put(static_cast<char>(symbol));
      } else if (symbol == 256) {
        return;
      } else {
        symbol -= 257;
        if (symbol >= 29) throw Invalid("an invalid length code");
        const int len = kLengthBase[symbol] + Bits(kLengthExtra[symbol]);
        symbol = Decode(distcode);
        if (symbol >= 30) throw Invalid("an invalid distance code");
        const size_t dist = static_cast<size_t>(kDistBase[symbol] + Bits(kDistExtra[symbol]));
        if (dist > out_->size()) throw Invalid("a distance back past the start of the data");
        for (int i = 0; i < len; ++i) Put((*out_)[out_->size() - dist]);
      }
    }
  }

  void Fixed() {
    static const auto tables = [] {
      std::pair<Huffman, Huffman> t;
      short lengths[kFixedLengthCodes];
      int s = 0;
      for (; s < 144; ++s) lengths[s] = 8;
      for (; s < 256; ++s) lengths[s] = 9;
      for (; s < 280; ++s) lengths[s] = 7;
      for (; s < kFixedLengthCodes; ++s) lengths[s] = 8;
      Construct(t.first, lengths, kFixedLengthCodes);
      for (s = 0; s < kMaxDistanceCodes; ++s) lengths[s] = 5;
      Construct(t.second, lengths, kMaxDistanceCodes);
      return t;
    }();
    Codes(tables.first, tables.second);
  }

  void Dynamic() {
    static const short kOrder[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
    const int nlen = Bits(5) + 257, ndist = Bits(5) + 1, ncode = Bits(4) + 4;
    if (nlen > kMaxLengthCodes || ndist > kMaxDistanceCodes) throw Invalid("too many length or distance codes");
    short lengths[kMaxLengthCodes + kMaxDistanceCodes];
    int index = 0;
    for (; index < ncode; ++index) lengths[kOrder[index]] = static_cast<short>(Bits(3));
    for (; index < 19; ++index) lengths[kOrder[index]] = 0;
    Huffman lencode, distcode;
    if (Construct(lencode, lengths, 19) != 0) throw Invalid("an incomplete code-length code");
    for (index = 0; index < nlen + ndist;) {
      int symbol = Decode(lencode);
      if (symbol < 16) {
        lengths[index++] = static_cast<short>(symbol);
        continue;
      }
      short len = 0;
      if (symbol == 16) {
        if (index == 0) throw Invalid("a repeated code length with nothing to repeat");
        len = lengths[index - 1];
        symbol = 3 + Bits(2);
      } else if (symbol == 17) {
        symbol = 3 + Bits(3);
      } else {
        symbol = 11 + Bits(7);
      }
      if (index + symbol > nlen + ndist) throw Invalid("code lengths past the end of their table");
      while (symbol--) lengths[index++] = len;
    }
    if (lengths[256] == 0) throw Invalid("no end-of-block code");
    int err = Construct(lencode, lengths, nlen);
    if (err < 0 || (err > 0 && nlen - lencode.count[0] != 1)) throw Invalid("an incomplete literal/length code");
    err = Construct(distcode, lengths + nlen, ndist);
    if (err < 0 || (err > 0 && ndist - distcode.count[0] != 1)) throw Invalid("an incomplete distance code");
    Codes(lencode, distcode);
  }

  const uint8_t* in_;
  size_t n_, pos_ = 0, size_;
  std::string* out_;
  uint64_t bitbuf_ = 0;
  int bitcnt_ = 0;
};

}  // namespace

bool Inflate(const void* data, size_t n, size_t size, std::string* out, std::string* why) {
  out->clear();
  out->reserve(size);
  try {
    Decoder(static_cast<const uint8_t*>(data), n, size, out).Run();
    return true;
  } catch (const Invalid& e) {
    *why = e.what();
    return false;
  }
}

}  // namespace whvs::model
