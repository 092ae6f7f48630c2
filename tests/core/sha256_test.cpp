#include "cep/core/sha256.hpp"

#include <gtest/gtest.h>

#include <cstddef>
#include <string>
#include <vector>

// Expected digests: NIST FIPS 180-4 example values (CSRC "SHA256.pdf", "SHA2_Additional") and,
// for the padding-boundary lengths and the 200-byte message, Python's hashlib.sha256 run once
// outside this test suite as an independent implementation.

namespace cep {
namespace {

std::string hexOf(Sha256& sha) { return toHex(sha.finish()); }

// A 200-byte message with every byte value pattern: byte i = (7 i + 3) mod 256.
std::string patternMessage() {
  std::string msg(200, '\0');
  for (std::size_t i = 0; i < msg.size(); ++i) msg[i] = static_cast<char>((i * 7 + 3) & 0xff);
  return msg;
}
constexpr const char* kPatternDigest = "2c7e18c942ef065b526a2d4e5546283749cd3ddfb51d8fc71f42717363685f46";

TEST(Sha256, HashesEmptyMessageToNistVector) {
  EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Sha256, HashesAbcToNistVector) {
  EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256, HashesTwoBlock448BitMessageToNistVector) {
  EXPECT_EQ(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, Hashes896BitMessageToNistVector) {
  EXPECT_EQ(sha256Hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmnopq"
                      "rsmnopqrstnopqrstu"),
            "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

TEST(Sha256, HashesOneMillionAToNistVector) {
  EXPECT_EQ(sha256Hex(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // The same message fed in 1000 pieces of 1000 bytes.
  Sha256 sha;
  const std::string piece(1000, 'a');
  for (int i = 0; i < 1000; ++i) sha.update(piece);
  EXPECT_EQ(hexOf(sha), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, PadsCorrectlyAroundBlockBoundaries) {
  // Lengths where the 0x80 byte and the 8-byte length land at the end of a block or spill into the next.
  const std::vector<std::pair<std::size_t, const char*>> cases = {
      {55, "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318"},
      {56, "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a"},
      {57, "f13b2d724659eb3bf47f2dd6af1accc87b81f09f59f2b75e5c0bed6589dfe8c6"},
      {63, "7d3e74a05d7db15bce4ad9ec0658ea98e3f06eeecf16b4c6fff2da457ddc2f34"},
      {64, "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb"},
      {65, "635361c48bb9eab14198e76ea8ab7f1a41685d6ad62aa9146d301d4f17eb0ae0"},
      {119, "31eba51c313a5c08226adf18d4a359cfdfd8d2e816b13f4af952f7ea6584dcfb"},
      {120, "2f3d335432c70b580af0e8e1b3674a7c020d683aa5f73aaaedfdc55af904c21c"},
      {127, "c57e9278af78fa3cab38667bef4ce29d783787a2f731d4e12200270f0c32320a"},
      {128, "6836cf13bac400e9105071cd6af47084dfacad4e5e302c94bfed24e013afb73e"},
  };
  for (const auto& [length, expected] : cases) {
    EXPECT_EQ(sha256Hex(std::string(length, 'a')), expected) << "length " << length;
  }
}

TEST(Sha256, HashesAllByteValuesLikeAnIndependentImplementation) {
  EXPECT_EQ(sha256Hex(patternMessage()), kPatternDigest);
}

TEST(Sha256, IncrementalUpdateSplitAtEveryOffsetEqualsOneShot) {
  const std::string msg = patternMessage();
  const std::string one_shot = sha256Hex(msg);
  ASSERT_EQ(one_shot, kPatternDigest);
  const std::string_view view(msg);
  for (std::size_t split = 0; split <= msg.size(); ++split) {
    Sha256 sha;
    sha.update(view.substr(0, split));
    sha.update(view.substr(split));
    EXPECT_EQ(hexOf(sha), one_shot) << "split at " << split;
  }
}

TEST(Sha256, ThreeWaySplitsAndByteByByteEqualOneShot) {
  const std::string msg = patternMessage();
  const std::string_view view(msg);
  for (std::size_t a = 0; a <= msg.size(); a += 13) {
    for (std::size_t b = a; b <= msg.size(); b += 17) {
      Sha256 sha;
      sha.update(view.substr(0, a));
      sha.update(view.substr(a, b - a));
      sha.update(view.substr(b));
      EXPECT_EQ(hexOf(sha), kPatternDigest) << "splits at " << a << ", " << b;
    }
  }
  Sha256 bytewise;
  for (char c : msg) bytewise.update(std::string_view(&c, 1));
  EXPECT_EQ(hexOf(bytewise), kPatternDigest);
}

TEST(Sha256, ByteSpanAndStringOverloadsAgree) {
  const std::string msg = patternMessage();
  std::vector<std::byte> bytes(msg.size());
  for (std::size_t i = 0; i < msg.size(); ++i) bytes[i] = static_cast<std::byte>(msg[i]);
  Sha256 sha;
  sha.update(std::span<const std::byte>(bytes));
  EXPECT_EQ(hexOf(sha), kPatternDigest);
}

TEST(Sha256, FinishResetsToEmptyMessage) {
  Sha256 sha;
  sha.update("abc");
  EXPECT_EQ(hexOf(sha), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(hexOf(sha), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  sha.update("abc");
  EXPECT_EQ(hexOf(sha), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256, DigestBytesAreMostSignificantFirst) {
  Sha256 sha;
  sha.update("abc");
  const Sha256::Digest d = sha.finish();
  EXPECT_EQ(d[0], 0xba);
  EXPECT_EQ(d[1], 0x78);
  EXPECT_EQ(d[31], 0xad);
}

}  // namespace
}  // namespace cep
