// Tests of the checksums (known vectors of RFC 1321 and of the zip CRC-32), of DEFLATE
// decoding (streams written by zlib) and of the
// verified reading of weights files: a WHVS-Net file damaged inside a tensor's bytes, cut
// short, or differing from the record beside it is refused with a message naming the file
// (and the zip entry), an intact one loads.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "whvs/core/test_support.h"
#include "whvs/model/checksum.h"
#include "whvs/model/inflate.h"
#include "whvs/model/weights_file.h"
#include "whvs/model/whvs_net.h"

namespace whvs::model {
namespace {
namespace fs = std::filesystem;

std::string Md5Of(const std::string& s) { return Md5Hex(s.data(), s.size()); }

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

TEST(ChecksumTest, Md5MatchesTheRfc1321Vectors) {
  EXPECT_EQ(Md5Of(""), "d41d8cd98f00b204e9800998ecf8427e");
  EXPECT_EQ(Md5Of("a"), "0cc175b9c0f1b6a831c399e269772661");
  EXPECT_EQ(Md5Of("abc"), "900150983cd24fb0d6963f7d28e17f72");
  EXPECT_EQ(Md5Of("message digest"), "f96b697d7cb7938d525a2f31aaf161d0");
  EXPECT_EQ(Md5Of("abcdefghijklmnopqrstuvwxyz"), "c3fcd3d76192e4007dfb496cca67e13b");
  EXPECT_EQ(Md5Of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789"),
            "d174ab98d277d9f5a5611c2c9f419d9f");
  std::string eighty;
  for (int i = 0; i < 8; ++i) eighty += "1234567890";
  EXPECT_EQ(Md5Of(eighty), "57edf4a22be3c955ac49da2e2107b67a");
  // A million 'a' fed in pieces that straddle the 64-byte blocks gives the one-piece digest.
  const std::string million(1000000, 'a');
  Md5 m;
  for (size_t i = 0, step = 1; i < million.size(); i += step, step = step % 97 + 13)
    m.Update(million.data() + i, std::min(step, million.size() - i));
  EXPECT_EQ(m.Hex(), "7707d6ae4e027c70eea2a935c2296f21");
  EXPECT_EQ(Md5Of(million), "7707d6ae4e027c70eea2a935c2296f21");
}

TEST(ChecksumTest, Crc32MatchesTheZipCheckValue) {
  EXPECT_EQ(Crc32("", 0), 0u);
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("The quick brown fox jumps over the lazy dog", 43), 0x414FA339u);
  // Continued over pieces of every length 0..20 (the 8-byte and the byte-wise paths).
  const std::string s = "The quick brown fox jumps over the lazy dog";
  for (size_t cut = 0; cut <= 20; ++cut)
    EXPECT_EQ(Crc32(s.data() + cut, s.size() - cut, Crc32(s.data(), cut)), 0x414FA339u) << cut;
}

// Raw DEFLATE streams written by zlib (wbits -15): a fixed-Huffman block, a dynamic one and a
// stored one decode to their input; damaged or cut streams, or another size, are refused.
TEST(InflateTest, DecodesZlibStreams) {
  const std::string text =
      "Sea frame: Z up (towards the cameras), mean water plane Z=0; origin at the orthogonal projection of cam0's "
      "centre onto the plane; X along the projection of cam0's optical axis onto the plane, Y = Z x X "
      "(right-handed). Units SI everywhere inside (m, s, rad, m/s). Files say their units.";
  ASSERT_EQ(text.size(), 285u);
  const std::string dynamic(
      "\x6d\x8f\xc1\x6e\xc2\x40\x0c\x44\x7f\x65\x6e\x0d\x52\x4a\x39\x83\xb8\x56\xea\x19\x21\xb5\xdc\xac\xac\xc9\xba\x4a\xec\xc8\x6b\x1a"
      "\xf8\x7b\x36\xe9\xad\xea\x75\xf4\xe6\x79\x7c\x62\xc2\xd5\x69\xe4\x3d\x2e\xb8\x4d\x68\xc2\x66\xf2\x54\x10\x99\xd1\xd5\xdc\xa9\x6c"
      "\x5a\x8c\x4c\x8a\x99\x82\x1d\xd3\x40\xca\xb8\x1c\x77\x07\x98\x4b\x2f\x0a\x8a\x95\x36\x8f\x6c\xbd\x29\x0d\x98\xdc\xbe\xb9\x0b\x31"
      "\x85\x5d\x17\xcd\xee\xa5\xa0\x63\x0d\xaf\x98\x86\xad\xfc\x2a\x3a\xe0\x13\x34\x98\xf6\xbf\xd1\x7f\x3d\x9b\x42\xba\x2a\xa5\xbb\x94"
      "\x3f\xed\x16\x5f\x38\xd6\xe1\xf7\x6a\x69\xea\x98\x1c\xaf\x99\x34\x71\xda\x6c\x71\x56\x89\x82\xd3\x07\xf8\x87\xfd\x31\x67\xae\xb7"
      "\x45\x8b\x24\x46\x33\xb6\x28\x2d\x9c\x52\xfd\xec\xad\x54\xf8\x5d\x06\x2e\x28\xf4\x58\xdc\xe2\xb8\x2d\xe5\xed\x13",
      188);
  ASSERT_EQ((static_cast<uint8_t>(dynamic[0]) >> 1) & 3, 2);  // BTYPE 2: dynamic Huffman
  std::string out, why;
  ASSERT_TRUE(Inflate(dynamic.data(), dynamic.size(), text.size(), &out, &why)) << why;
  EXPECT_EQ(out, text);
  EXPECT_EQ(Crc32(out.data(), out.size()), 0x0edad6fbu);  // zlib.crc32 of the text

  const std::string hello = "hello, hello, hello wave";
  const std::string fixed("\xcb\x48\xcd\xc9\xc9\xd7\x51\xc8\x40\xa2\x14\xca\x13\xcb\x52\x01", 16);
  ASSERT_EQ((static_cast<uint8_t>(fixed[0]) >> 1) & 3, 1);  // fixed Huffman, with back-references
  ASSERT_TRUE(Inflate(fixed.data(), fixed.size(), hello.size(), &out, &why)) << why;
  EXPECT_EQ(out, hello);
  const std::string stored = std::string("\x01\x18\x00\xe7\xff", 5) + hello;
  ASSERT_TRUE(Inflate(stored.data(), stored.size(), hello.size(), &out, &why)) << why;
  EXPECT_EQ(out, hello);

  EXPECT_FALSE(Inflate(dynamic.data(), dynamic.size() / 2, text.size(), &out, &why));
  EXPECT_EQ(why, "the compressed data end early");
  EXPECT_FALSE(Inflate(fixed.data(), fixed.size(), hello.size() - 1, &out, &why));
  EXPECT_EQ(why, "decodes to more than 23 bytes");
  EXPECT_FALSE(Inflate(fixed.data(), fixed.size(), hello.size() + 1, &out, &why));
  EXPECT_EQ(why, "decodes to 24 bytes, not 25");
  std::string bad_stored = stored;
  bad_stored[3] = 0;  // the complement of the length
  EXPECT_FALSE(Inflate(bad_stored.data(), bad_stored.size(), hello.size(), &out, &why));
  EXPECT_EQ(why, "a stored block's length and its complement disagree");
  const std::string reserved("\x07", 1);  // BFINAL 1, BTYPE 3
  EXPECT_FALSE(Inflate(reserved.data(), reserved.size(), 1, &out, &why));
  EXPECT_EQ(why, "a block of the reserved type 3");
}

class WeightsFileTest : public ::testing::Test {
 protected:
  // A small WHVS-Net saved to dir/net.pt; returns the path.
  static fs::path SaveSmallNet(const fs::path& dir) {
    torch::manual_seed(3);
    WhvsNet net(WhvsNetOptions().num_scales(1).reference_channels({16}).decoder_hidden(8).attention_key_dim(4)
                    .feature_dim(32));
    const fs::path p = dir / "net.pt";
    SaveWhvsNet(net, p.string());
    return p;
  }
  // The largest stored entry (a weight tensor's bytes).
  static ZipEntry Largest(const std::vector<ZipEntry>& entries) {
    ZipEntry best;
    for (const auto& e : entries)
      if (e.method == 0 && e.size > best.size) best = e;
    return best;
  }
  // The first deflated entry (TorchScript code).
  static ZipEntry FirstDeflated(const std::vector<ZipEntry>& entries) {
    for (const auto& e : entries)
      if (e.method == 8) return e;
    ADD_FAILURE() << "no deflated entry";
    return {};
  }
};

TEST_F(WeightsFileTest, ReadsTheEntriesOfASavedNetwork) {
  const fs::path p = SaveSmallNet(testing::TestDir());
  const std::string bytes = ReadBytes(p);
  const auto entries = ReadZipEntries(bytes, p.string());
  ASSERT_GT(entries.size(), 10u);
  bool has_data_pkl = false;
  int deflated = 0;
  for (const auto& e : entries) {
    ASSERT_LE(e.data_offset + e.stored_size, bytes.size());
    std::string decoded = bytes.substr(e.data_offset, e.stored_size), why;
    if (e.method == 8) {
      ++deflated;
      ASSERT_TRUE(Inflate(bytes.data() + e.data_offset, e.stored_size, e.size, &decoded, &why)) << e.name << why;
      EXPECT_LT(e.stored_size, e.size);
    } else {
      ASSERT_EQ(e.method, 0u);
      EXPECT_EQ(e.stored_size, e.size);
    }
    EXPECT_EQ(Crc32(decoded.data(), e.size), e.crc32) << e.name;
    has_data_pkl |= e.name.size() > 9 && e.name.compare(e.name.size() - 9, 9, "/data.pkl") == 0;
  }
  EXPECT_TRUE(has_data_pkl);
  EXPECT_GT(deflated, 0);  // libtorch deflates its larger code entries
  EXPECT_GE(Largest(entries).size, 1000u);  // a convolution's weights
  const MappedFile verified = OpenVerifiedTorchFile(p.string());
  EXPECT_EQ(verified.view(), bytes);
  auto net = LoadWhvsNet(p.string());
  EXPECT_EQ(net->options.num_scales(), 1);
  EXPECT_EQ(net->options.feature_dim(), 32);
}

TEST_F(WeightsFileTest, RefusesBytesFlippedInsideAnEntry) {
  const fs::path p = SaveSmallNet(testing::TestDir());
  std::string bytes = ReadBytes(p);
  const ZipEntry e = Largest(ReadZipEntries(bytes, p.string()));
  for (uint64_t i = 0; i < std::min<uint64_t>(400, e.size); ++i) bytes[e.data_offset + i] ^= 0x5A;
  WriteBytes(p, bytes);
  // The zip stays valid: libtorch alone reads it without complaint.
  EXPECT_NO_THROW({
    torch::serialize::InputArchive a;
    a.load_from(p.string());
  });
  testing::ExpectError([&] { LoadWhvsNet(p.string()); },
                       {p.string() + ": checksum mismatch in zip entry " + e.name, "the zip records", "damaged"});
  // A single flipped bit is found too.
  bytes = ReadBytes(SaveSmallNet(p.parent_path()));
  bytes[e.data_offset + e.size / 2] ^= 0x01;
  WriteBytes(p, bytes);
  testing::ExpectError([&] { OpenVerifiedTorchFile(p.string()); }, {p.string(), e.name, "CRC-32"});
  // A byte flipped inside a deflated entry: it no longer decodes, or decodes to other bytes.
  bytes = ReadBytes(SaveSmallNet(p.parent_path()));
  const ZipEntry code = FirstDeflated(ReadZipEntries(bytes, p.string()));
  bytes[code.data_offset + code.stored_size / 2] ^= 0x20;
  WriteBytes(p, bytes);
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {p.string() + ": ", "zip entry " + code.name, "damaged"});
}

TEST_F(WeightsFileTest, ChecksTheRecordBesideTheWeights) {
  const fs::path dir = testing::TestDir();
  const fs::path p = SaveSmallNet(dir), record = dir / "net.json";
  EXPECT_EQ(WeightsRecordPath(p.string()), record.string());
  std::string bytes = ReadBytes(p);
  const std::string md5 = Md5Of(bytes);
  nlohmann::json j = {{"file", "net.pt"}, {"md5", md5}, {"bytes", bytes.size()}};
  std::ofstream(record) << j.dump(1);
  EXPECT_EQ(LoadWhvsNet(p.string())->options.feature_dim(), 32);
  // One byte flipped: the MD5 differs from the record's (checked before the CRC-32s).
  const ZipEntry e = Largest(ReadZipEntries(bytes, p.string()));
  bytes[e.data_offset + 7] ^= 0x10;
  WriteBytes(p, bytes);
  testing::ExpectError([&] { LoadWhvsNet(p.string()); },
                       {p.string() + ": checksum mismatch (md5 " + Md5Of(bytes) + ", the record " + record.string() +
                            " says " + md5 + "): the weights are damaged or not the ones recorded"});
  // Another size than the record's.
  WriteBytes(p, bytes + "x");
  testing::ExpectError([&] { LoadWhvsNet(p.string()); },
                       {p.string() + ": size mismatch (" + std::to_string(bytes.size() + 1) + " bytes, the record " +
                            record.string() + " says " + std::to_string(bytes.size()) + ")"});
  // A record whose md5 is not one, or that is not JSON, is an error naming the record.
  std::ofstream(record) << nlohmann::json({{"md5", "12ab"}}).dump();
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {record.string(), "field md5", "32 hex digits"});
  std::ofstream(record) << "{\"md5\": ";
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {record.string(), "not valid JSON"});
  // A JSON file without "md5" is not a checksum record: only the CRC-32s are checked.
  WriteBytes(p, bytes);
  std::ofstream(record) << nlohmann::json({{"steps", 10}}).dump();
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {p.string(), "checksum mismatch in zip entry " + e.name});
}

TEST_F(WeightsFileTest, RefusesTruncatedAndForeignFiles) {
  const fs::path dir = testing::TestDir();
  const fs::path p = SaveSmallNet(dir);
  const std::string bytes = ReadBytes(p);
  for (size_t keep : {bytes.size() - 1, bytes.size() / 2, size_t(100), size_t(0)}) {
    WriteBytes(p, bytes.substr(0, keep));
    testing::ExpectError([&] { LoadWhvsNet(p.string()); },
                         {p.string() + ": not a complete zip archive (" + std::to_string(keep) + " bytes", "truncated"});
  }
  // The central directory cut out of the middle: the end record points past it.
  WriteBytes(p, bytes.substr(0, bytes.size() - 300) + bytes.substr(bytes.size() - 98));
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {p.string(), "damaged"});
  // An entry compressed with bzip2 (method 12): not what torch::save writes.
  std::string bzip2 = bytes;
  const size_t cd = bzip2.find(std::string("PK\x01\x02", 4));
  ASSERT_NE(cd, std::string::npos);
  bzip2[cd + 10] = 12;
  WriteBytes(p, bzip2);
  testing::ExpectError([&] { LoadWhvsNet(p.string()); }, {p.string(), "compression method 12", "uncompressed"});
  testing::ExpectError([&] { LoadWhvsNet((dir / "none.pt").string()); }, {(dir / "none.pt").string(), "not found"});
}

// The shipped weights pass, with the record beside them (models/whvsnet.json); the same
// file with 400 bytes flipped inside a tensor is refused by the record's MD5 and, copied
// without its record, by the entry's CRC-32. Prints the cost of verifying it.
TEST_F(WeightsFileTest, ShippedWeightsVerifyAndADamagedCopyIsRefused) {
  const fs::path shipped = fs::path(WHVS_SOURCE_DIR) / "models" / "whvsnet.pt";
  if (!fs::exists(shipped)) GTEST_SKIP() << shipped << " not present";
  const auto t0 = std::chrono::steady_clock::now();
  const MappedFile file = OpenVerifiedTorchFile(shipped.string());
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::string bytes(file.view());
  std::string md5;
  const auto t1 = std::chrono::steady_clock::now();
  md5 = Md5Of(bytes);
  const auto t2 = std::chrono::steady_clock::now();
  VerifyZipChecksums(bytes, shipped.string());
  const auto t3 = std::chrono::steady_clock::now();
  std::printf("%s: %zu bytes, mapped + verified in %.1f ms (MD5 %.1f ms, zip walk + CRC-32 %.1f ms)\n",
              shipped.c_str(), bytes.size(), ms, std::chrono::duration<double, std::milli>(t2 - t1).count(),
              std::chrono::duration<double, std::milli>(t3 - t2).count());
  // For scale: loading the network (verification included).
  const auto t4 = std::chrono::steady_clock::now();
  const auto net = LoadWhvsNet(shipped.string());
  std::printf("LoadWhvsNet: %.1f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t4).count());
  EXPECT_GT(CountParameters(*net), 1000000);
  const auto record = nlohmann::json::parse(ReadBytes(fs::path(WHVS_SOURCE_DIR) / "models" / "whvsnet.json"));
  EXPECT_EQ(md5, record.at("md5").get<std::string>());
  EXPECT_EQ(bytes.size(), record.at("bytes").get<uint64_t>());

  const fs::path dir = testing::TestDir();
  std::string bad = bytes;
  const ZipEntry e = Largest(ReadZipEntries(bytes, shipped.string()));
  for (uint64_t i = 0; i < 400; ++i) bad[e.data_offset + e.size / 2 + i] ^= 0xFF;
  WriteBytes(dir / "whvsnet.pt", bad);
  fs::copy_file(fs::path(WHVS_SOURCE_DIR) / "models" / "whvsnet.json", dir / "whvsnet.json");
  testing::ExpectError([&] { LoadWhvsNet((dir / "whvsnet.pt").string()); },
                       {"checksum mismatch (md5 " + Md5Of(bad) + ", the record " + (dir / "whvsnet.json").string() +
                        " says " + record.at("md5").get<std::string>() + ")"});
  fs::rename(dir / "whvsnet.pt", dir / "bad.pt");
  testing::ExpectError([&] { LoadWhvsNet((dir / "bad.pt").string()); },
                       {(dir / "bad.pt").string() + ": checksum mismatch in zip entry " + e.name});
}

}  // namespace
}  // namespace whvs::model
