// terminalSafe() and TerminalSafeBuf (app/offline/terminal_text.hpp, issue 17): what reaches the
// terminal from input text. Expected strings are written out by hand from RFC 3629.
#include <gtest/gtest.h>

#include "terminal_text.hpp"
#include "wording.hpp"

#include <sstream>
#include <utility>
#include <string>

namespace {

using imucal::app::TerminalSafeBuf;
using imucal::app::terminalSafe;

TEST(TerminalSafe, KeepsPrintableUtf8AndEscapesEveryOtherByte) {
  EXPECT_EQ(terminalSafe("imu0 ax 1.5 g"), "imu0 ax 1.5 g");
  EXPECT_EQ(terminalSafe("\xc2\xb5T \xe2\x88\x9a \xf0\x9f\x99\x82"), "\xc2\xb5T \xe2\x88\x9a \xf0\x9f\x99\x82");  // µ √ 🙂
  EXPECT_EQ(terminalSafe("\x1b[2J\x07"), "\\x1b[2J\\x07");
  EXPECT_EQ(terminalSafe(std::string("a\0b", 3)), "a\\x00b");
  EXPECT_EQ(terminalSafe("\x7f"), "\\x7f");                    // DEL
  EXPECT_EQ(terminalSafe("\xc2\x9b" "1m"), "\\xc2\\x9b1m");       // U+009B, the C1 CSI
  EXPECT_EQ(terminalSafe("\xc2\xa0"), "\xc2\xa0");             // U+00A0 is printable
  EXPECT_EQ(terminalSafe("bad\xff"), "bad\\xff");
  EXPECT_EQ(terminalSafe("\x80"), "\\x80");                    // a lone continuation byte
  EXPECT_EQ(terminalSafe("\xc0\xaf"), "\\xc0\\xaf");            // overlong '/'
  EXPECT_EQ(terminalSafe("\xe0\x80\xaf"), "\\xe0\\x80\\xaf");    // overlong, 3 bytes
  EXPECT_EQ(terminalSafe("\xed\xa0\x80"), "\\xed\\xa0\\x80");    // a surrogate, U+D800
  EXPECT_EQ(terminalSafe("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");  // beyond U+10FFFF
  EXPECT_EQ(terminalSafe("\xe2\x88"), "\\xe2\\x88");            // truncated
  EXPECT_EQ(terminalSafe("\xe2\x88x"), "\\xe2\\x88x");
  EXPECT_EQ(terminalSafe("a\tb\nc\r"), "a\\x09b\\x0ac\\x0d");
  EXPECT_EQ(terminalSafe("a\tb\nc\r", /*keep_line_breaks=*/true), "a\tb\nc\\x0d");
  EXPECT_EQ(terminalSafe("C:\\x1b"), "C:\\x1b");  // a backslash stays itself
}

TEST(TerminalSafe, TheStreamBufferJoinsASequenceSplitAcrossWritesAndEscapesTheRest) {
  std::ostringstream sink;
  {
    TerminalSafeBuf buf(sink.rdbuf());
    std::ostream out(&buf);
    out << "\xe2" << "\x88" << "\x9a ok\n";  // √ in three writes
    out << "cell '\x1b[2J' bad \xff\n";
    out << "end \xe2\x88";  // unfinished at the end: written escaped at destruction
    out.flush();
    EXPECT_EQ(sink.str(), "\xe2\x88\x9a ok\ncell '\\x1b[2J' bad \\xff\nend ");
  }
  EXPECT_EQ(sink.str(), "\xe2\x88\x9a ok\ncell '\\x1b[2J' bad \\xff\nend \\xe2\\x88");
}

}  // namespace

// app/offline/wording.hpp: the counts and ordinals of messages and figure notes.
TEST(Wording, CountsAndOrdinalsInEnglish) {
  using imucal::app::counted;
  using imucal::app::ordinal;
  EXPECT_EQ(counted(1, "figure"), "1 figure");
  EXPECT_EQ(counted(0, "figure"), "0 figures");
  EXPECT_EQ(counted(2, "figure"), "2 figures");
  const std::pair<std::size_t, const char*> cases[] = {{1, "1st"},   {2, "2nd"},     {3, "3rd"},    {4, "4th"},
                                                       {11, "11th"}, {12, "12th"},   {13, "13th"},  {21, "21st"},
                                                       {22, "22nd"}, {103, "103rd"}, {111, "111th"}, {112, "112th"}};
  for (const auto& [n, text] : cases) EXPECT_EQ(ordinal(n), text) << n;
}
