#include <imucal/hardware/line_framer.hpp>

namespace imucal::hw {

LineFramer::LineFramer(std::size_t max_line_bytes, bool sync)
    : buf_(max_line_bytes == 0 ? 1 : max_line_bytes, '\0'), syncing_(sync) {}

bool LineFramer::reset(bool sync) {
  const bool had = size_ != 0 || dropping_;
  size_ = 0;
  garbled_ = false;
  dropping_ = false;
  last_was_cr_ = false;
  syncing_ = sync;
  return had;
}

}  // namespace imucal::hw
