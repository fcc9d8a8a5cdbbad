// DBC parsing and the signal codec: hand-computed layouts, an independent bit-by-bit reference for every width,
// byte order and signedness, error reporting, and the real opendbc files.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "liwo/drivers/dbc.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

constexpr const char* kSmallDbc = R"(VERSION "1.0"

NS_ :
    NS_DESC_
    CM_
    BA_DEF_

BS_:

BU_: ABS GW

BO_ 100 STATUS: 8 ABS
 SG_ SPEED : 7|16@0+ (0.01,0) [0|655.35] "km/h" GW
 SG_ TEMP : 16|8@1- (0.5,-10) [-74|53.5] "degC" GW
 SG_ FLAG : 24|1@1+ (1,0) [0|1] "" GW

BO_ 2147484672 EXT_MSG: 4 GW
 SG_ MODE M : 0|2@1+ (1,0) [0|3] "" ABS
 SG_ A m0 : 8|8@1+ (1,0) [0|255] "" ABS
 SG_ B m1 : 8|8@1+ (2,0) [0|510] "" ABS
 SG_ C m2M : 16|4@1+ (1,0) [0|15] "" ABS

CM_ SG_ 100 SPEED "a comment
that spans two lines; with a semicolon";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_ "GenMsgCycleTime" BO_ 100 20;
VAL_ 100 FLAG 1 "on" 0 "off" ;
VAL_ 999 NOPE 1 "ignored";
)";

TEST(Dbc, ParsesMessagesSignalsAndSkipsTheRest) {
  const DbcDatabase db = parseDbc(kSmallDbc, "small.dbc");
  ASSERT_EQ(db.messages.size(), 2u);
  const DbcMessage* st = db.message(100);
  ASSERT_NE(st, nullptr);
  EXPECT_EQ(st->name, "STATUS");
  EXPECT_EQ(st->dlc, 8u);
  EXPECT_EQ(st->transmitter, "ABS");
  ASSERT_EQ(st->signals.size(), 3u);
  const DbcSignal* sp = st->signal("SPEED");
  ASSERT_NE(sp, nullptr);
  EXPECT_EQ(sp->order, DbcByteOrder::Motorola);
  EXPECT_EQ(sp->start_bit, 7u);
  EXPECT_EQ(sp->bit_length, 16u);
  EXPECT_FALSE(sp->is_signed);
  EXPECT_DOUBLE_EQ(sp->factor, 0.01);
  EXPECT_DOUBLE_EQ(sp->max, 655.35);
  EXPECT_EQ(sp->unit, "km/h");
  const DbcSignal* te = st->signal("TEMP");
  ASSERT_NE(te, nullptr);
  EXPECT_TRUE(te->is_signed);
  EXPECT_EQ(te->order, DbcByteOrder::Intel);
  EXPECT_DOUBLE_EQ(te->offset, -10.0);
  EXPECT_DOUBLE_EQ(te->min, -74.0);
  const DbcSignal* fl = st->signal("FLAG");
  ASSERT_NE(fl, nullptr);
  ASSERT_EQ(fl->values.size(), 2u);
  EXPECT_EQ(fl->values.at(1), "on");

  const DbcMessage* ex = db.message(1024, true);
  ASSERT_NE(ex, nullptr);
  EXPECT_EQ(db.message("EXT_MSG"), ex);
  EXPECT_EQ(db.message(1024, false), nullptr);
  ASSERT_NE(ex->multiplexor(), nullptr);
  EXPECT_EQ(ex->multiplexor()->name, "MODE");
  EXPECT_EQ(ex->signal("B")->mux, DbcMux::Multiplexed);
  EXPECT_EQ(ex->signal("B")->mux_value, 1u);
  EXPECT_TRUE(ex->signal("C")->also_multiplexor);
  EXPECT_EQ(ex->signal("C")->mux_value, 2u);
}

TEST(Dbc, DecodesHandComputedFrames) {
  const DbcDatabase db = parseDbc(kSmallDbc);
  const DbcMessage& st = *db.message(100);
  CanFrame f;
  f.id = 100;
  f.len = 8;
  f.data = {0x12, 0x34, 0xF6, 0x01};  // SPEED = 0x1234 big-endian; TEMP = -10 raw; FLAG = 1
  EXPECT_DOUBLE_EQ(*dbcDecode(*st.signal("SPEED"), f), 0x1234 * 0.01);
  EXPECT_DOUBLE_EQ(*dbcDecode(*st.signal("TEMP"), f), -10 * 0.5 - 10);
  EXPECT_DOUBLE_EQ(*dbcDecode(*st.signal("FLAG"), f), 1.0);
  f.len = 1;  // too short for SPEED (needs 2 bytes)
  EXPECT_FALSE(dbcDecode(*st.signal("SPEED"), f).has_value());

  // Motorola across bytes: start bit 3, 12 bits = low nibble of byte 0 (MSBs) then all of byte 1.
  DbcSignal m;
  m.order = DbcByteOrder::Motorola;
  m.start_bit = 3;
  m.bit_length = 12;
  CanFrame g;
  g.len = 2;
  g.data = {0xA5, 0x3C};
  EXPECT_EQ(*dbcExtractRaw(m, g), 0x53C);
  // Intel across bytes: start bit 4, 12 bits = high nibble of byte 0 (LSBs) then all of byte 1.
  DbcSignal i;
  i.start_bit = 4;
  i.bit_length = 12;
  EXPECT_EQ(*dbcExtractRaw(i, g), 0x3CA);
}

TEST(Dbc, MultiplexedSignalsDecodeOnlyWhenSelected) {
  const DbcDatabase db = parseDbc(kSmallDbc);
  const DbcMessage& ex = *db.message(1024, true);
  CanFrame f;
  f.id = 1024;
  f.extended = true;
  f.len = 4;
  f.data = {0x01, 21, 0x0F};
  EXPECT_FALSE(dbcDecode(ex, *ex.signal("A"), f).has_value());
  EXPECT_DOUBLE_EQ(*dbcDecode(ex, *ex.signal("B"), f), 42.0);
  EXPECT_FALSE(dbcDecode(ex, *ex.signal("C"), f).has_value());
  f.data[0] = 0x00;
  EXPECT_DOUBLE_EQ(*dbcDecode(ex, *ex.signal("A"), f), 21.0);
  EXPECT_DOUBLE_EQ(*dbcDecode(ex, *ex.signal("MODE"), f), 0.0);
}

// Independent reference: walk the bits one at a time in DBC sawtooth numbering.
uint64_t referenceExtract(const DbcSignal& s, const CanFrame& f) {
  uint64_t raw = 0;
  int pos = static_cast<int>(s.start_bit);
  for (uint32_t k = 0; k < s.bit_length; ++k) {
    const uint64_t bit = (f.data[static_cast<size_t>(pos / 8)] >> (pos % 8)) & 1u;
    if (s.order == DbcByteOrder::Intel) {
      raw |= bit << k;
      ++pos;
    } else {
      raw = (raw << 1) | bit;
      pos = (pos % 8 == 0) ? pos + 15 : pos - 1;
    }
  }
  return raw;
}

TEST(Dbc, RoundTripsEveryWidthBothOrdersSignedAndUnsigned) {
  std::mt19937_64 rng(7);
  int checked = 0;
  for (auto order : {DbcByteOrder::Intel, DbcByteOrder::Motorola}) {
    for (bool is_signed : {false, true}) {
      for (uint32_t len = 1; len <= 64; ++len) {
        for (uint32_t start = 0; start < 64; start += 5) {
          DbcSignal s;
          s.order = order;
          s.is_signed = is_signed;
          s.bit_length = len;
          s.start_bit = start;
          s.factor = 0.5;
          s.offset = -3.0;
          CanFrame f;
          f.len = 16;
          for (auto& b : f.data) b = static_cast<uint8_t>(rng());
          const CanFrame background = f;
          const uint64_t mask = len == 64 ? ~0ull : (1ull << len) - 1;
          const uint64_t bits = rng() & mask;
          int64_t raw = static_cast<int64_t>(bits);
          if (is_signed && len < 64 && ((bits >> (len - 1)) & 1u)) raw = static_cast<int64_t>(bits | ~mask);
          if (!dbcInsertRaw(s, raw, f)) {
            // Only allowed when the signal reaches past 16 bytes; none of these do.
            ADD_FAILURE() << "insert failed len=" << len << " start=" << start;
            continue;
          }
          ASSERT_EQ(referenceExtract(s, f), bits) << "len=" << len << " start=" << start;
          ASSERT_EQ(*dbcExtractRaw(s, f), raw) << "len=" << len << " start=" << start;
          // Bits outside the signal are untouched: re-inserting the background's value restores it exactly.
          const int64_t old_raw = *dbcExtractRaw(s, background);
          CanFrame restored = f;
          ASSERT_TRUE(dbcInsertRaw(s, old_raw, restored));
          ASSERT_EQ(restored.data, background.data);
          // Physical round trip through encode/decode, exact for values on the raw grid.
          if (len <= 52) {
            const double phys = static_cast<double>(raw) * s.factor + s.offset;
            CanFrame e = background;
            ASSERT_TRUE(dbcEncode(s, phys, e));
            ASSERT_EQ(*dbcDecode(s, e), phys);
          }
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 2 * 2 * 64 * 13);
}

TEST(Dbc, EncodeRoundsAndClamps) {
  DbcSignal s;
  s.bit_length = 8;
  s.factor = 0.1;
  CanFrame f;
  f.len = 8;
  EXPECT_TRUE(dbcEncode(s, 12.34, f));
  EXPECT_EQ(f.data[0], 123);
  EXPECT_FALSE(dbcEncode(s, 1000.0, f));  // clamped to 255
  EXPECT_EQ(f.data[0], 255);
  EXPECT_FALSE(dbcEncode(s, -1.0, f));
  EXPECT_EQ(f.data[0], 0);
  EXPECT_FALSE(dbcEncode(s, std::nan(""), f));
  s.is_signed = true;
  EXPECT_FALSE(dbcEncode(s, -20.0, f));  // clamped to -128
  EXPECT_EQ(f.data[0], 0x80);
  EXPECT_TRUE(dbcEncode(s, -12.8, f));
  EXPECT_EQ(*dbcDecode(s, f), -128 * 0.1);
  s.start_bit = 60;  // needs 9 bytes
  EXPECT_FALSE(dbcEncode(s, 1.0, f));
}

TEST(Dbc, AcceptsByteOrderMarkAndCrlf) {
  const DbcDatabase db =
      parseDbc("\xEF\xBB\xBFVERSION \"\"\r\n\r\nBO_ 5 M: 2 X\r\n SG_ S : 0|12@1+ (1,0) [0|0] \"\" X\r\n");
  ASSERT_EQ(db.messages.size(), 1u);
  ASSERT_EQ(db.messages[0].signals.size(), 1u);
  EXPECT_EQ(db.messages[0].signals[0].bit_length, 12u);
}

void expectParseError(const std::string& text, int line) {
  try {
    parseDbc(text, "bad.dbc");
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const DbcParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.source(), "bad.dbc");
    EXPECT_NE(std::string(e.what()).find("bad.dbc:" + std::to_string(line)), std::string::npos) << e.what();
  }
}

TEST(Dbc, ErrorsNameFileAndLine) {
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 0|8@2+ (1,0) [0|0] \"\" X\n", 2);     // byte order
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 0|0@1+ (1,0) [0|0] \"\" X\n", 2);     // zero length
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 0|65@1+ (1,0) [0|0] \"\" X\n", 2);    // too long
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 0|8@1+ (1,0 [0|0] \"\" X\n", 2);      // missing ')'
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 0|8@1+ (0,0) [0|0] \"\" X\n", 2);     // zero factor
  expectParseError("\n\n SG_ S : 0|8@1+ (1,0) [0|0] \"\" X\n", 3);               // no message
  expectParseError("BO_ 1 A: 8 X\nBO_ 1 B: 8 X\n", 2);                           // duplicate id
  expectParseError("BO_ x A: 8 X\n", 1);                                         // bad id
  expectParseError("BO_ 1 A: 8 X\n SG_ S : 500|16@1+ (1,0) [0|0] \"\" X\n", 2);  // beyond 64 bytes
  expectParseError("BO_ 1 A: 8 X\n SG_ S Q : 0|8@1+ (1,0) [0|0] \"\" X\n", 2);   // bad mux
  expectParseError("BO_ 1 A: 8 X\n\n\nCM_ \"never closed\n\n", 4);               // open string
  expectParseError("BO_ 1 A: 8 X\n$$$\n", 2);                                    // garbage
  EXPECT_THROW(loadDbc("/nonexistent/file.dbc"), DbcParseError);
}

struct RealDbc {
  const char* file;
  size_t messages;
  size_t signals;
};

TEST(Dbc, AllRealOpendbcFilesParse) {
  LIWO_REQUIRE_SHARED_DATA(dir, "dbc");
  // Counts of "BO_ " and " SG_ " lines in each file (grep -c).
  const RealDbc files[] = {{"_honda_common.dbc", 23, 160},
                           {"_toyota_2017.dbc", 50, 310},
                           {"fca_giorgio.dbc", 37, 155},
                           {"hyundai_can.dbc", 146, 1325},
                           {"toyota_nodsu_pt.dbc", 5, 34}};
  for (const auto& rf : files) {
    SCOPED_TRACE(rf.file);
    DbcDatabase db;
    ASSERT_NO_THROW(db = loadDbc(dir / rf.file));
    EXPECT_EQ(db.messages.size(), rf.messages);
    size_t n = 0;
    for (const auto& m : db.messages) n += m.signals.size();
    EXPECT_EQ(n, rf.signals);
  }
  const DbcDatabase toyota = loadDbc(dir / "_toyota_2017.dbc");
  const DbcMessage* ws = toyota.message(0xAA);
  ASSERT_NE(ws, nullptr);
  EXPECT_EQ(ws->name, "WHEEL_SPEEDS");
  const DbcSignal* fr = ws->signal("WHEEL_SPEED_FR");
  ASSERT_NE(fr, nullptr);
  EXPECT_EQ(fr->order, DbcByteOrder::Motorola);
  EXPECT_EQ(fr->start_bit, 6u);
  EXPECT_EQ(fr->bit_length, 15u);
  EXPECT_DOUBLE_EQ(fr->offset, -67.67);
  // The first WHEEL_SPEEDS frame of the comma2k19 log: FR raw 0x25B5.
  CanFrame f;
  f.id = 0xAA;
  f.len = 8;
  f.data = {0x25, 0xB5, 0x25, 0xB5, 0x25, 0xA0, 0x25, 0x8D};
  EXPECT_NEAR(*dbcDecode(*fr, f), 0x25B5 * 0.01 - 67.67, 1e-9);
  EXPECT_NEAR(*dbcDecode(*ws->signal("WHEEL_SPEED_RL"), f), 0x258D * 0.01 - 67.67, 1e-9);

  const DbcDatabase honda = loadDbc(dir / "_honda_common.dbc");
  const DbcSignal* epb = honda.message(450)->signal("EPB_STATE");
  ASSERT_NE(epb, nullptr);
  EXPECT_EQ(epb->values.at(3), "engaged");
  const DbcSignal* la = honda.message(148)->signal("LONG_ACCEL");
  ASSERT_NE(la, nullptr);
  EXPECT_TRUE(la->is_signed);
  EXPECT_DOUBLE_EQ(la->factor, -0.02);

  const DbcDatabase fca = loadDbc(dir / "fca_giorgio.dbc");
  const DbcMessage* mx = fca.message(1046);
  ASSERT_NE(mx, nullptr);
  ASSERT_NE(mx->multiplexor(), nullptr);
  EXPECT_EQ(mx->multiplexor()->name, "MUX");
}

}  // namespace
}  // namespace liwo
