// takeN: what a transport::Reader receives within a timeout, for the in-process DDS tests.
#pragma once

#include <imucal/transport/endpoints.hpp>

#include <chrono>
#include <cstddef>
#include <vector>

namespace imucal::test {

/// Takes until `n` messages arrived or `timeout` passed; what arrived, in order.
template <class Msg>
std::vector<Msg> takeN(transport::Reader<Msg>& r, std::size_t n,
                       std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  std::vector<Msg> out;
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (out.size() < n && std::chrono::steady_clock::now() < end) r.takeWait(out, std::chrono::milliseconds(100));
  return out;
}

}  // namespace imucal::test
