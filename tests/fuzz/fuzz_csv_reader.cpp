// libFuzzer target: SampleCsvReader over a whole file. Input byte 0 picks the layout (or, when
// its top bit is set, a file whose first line is the header) and skip_bad; the rest is the file,
// written to an in-memory file (memfd) and read through /proc/self/fd. Properties: no crash or
// sanitizer report, finite samples, errors carry a line number inside the file.
#include <imucal/hardware/sample_file.hpp>

#include <cstdint>
#include <cstdlib>
#include <string>

#include <sys/mman.h>
#include <unistd.h>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace imucal;
  if (size < 1) return 0;
  const fuzz::Layout layout = fuzz::layoutFor(data[0] & 0x3F);
  hw::CsvOptions o;
  if ((data[0] & 0x80) == 0) o.columns = layout.columns;
  o.scale = layout.scale;
  o.skip_bad = (data[0] & 0x40) != 0;
  o.partial_axes = (data[0] & 0x01) != 0;
  ++data;
  --size;
  const int fd = ::memfd_create("imucal_fuzz_csv", MFD_CLOEXEC);
  if (fd < 0) return 0;
  std::size_t lines = 1;
  for (std::size_t i = 0; i < size; ++i) lines += data[i] == '\n' ? 1 : 0;
  for (std::size_t off = 0; off < size;) {
    const ssize_t n = ::write(fd, data + off, size - off);
    if (n <= 0) break;
    off += static_cast<std::size_t>(n);
  }
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  auto reader = hw::SampleCsvReader::open(path, o);
  if (reader) {
    for (;;) {
      auto s = reader.value().next();
      if (!s) {
        if (s.error().line > lines) std::abort();  // an error names a line of the file
        break;
      }
      if (!s.value()) break;
      fuzz::requireFinite(*s.value(), "SampleCsvReader");
    }
    (void)reader.value().estimatedRemainingLines();
  }
  ::close(fd);
  return 0;
}
