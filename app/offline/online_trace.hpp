#pragma once
// `calibrate --trace FILE`: the online estimates every K samples as CSV, for `imucal report`.
#include <imucal/estimator/online_pipeline.hpp>

#include "json_io.hpp"

#include <cstddef>
#include <iosfwd>
#include <vector>

namespace imucal::app {

/// Writes the trace's header to out, and returns the observer for runOnline() that writes a row
/// per estimator every `every` samples: the estimate and its standard deviations (accel in g,
/// mag in µT or field units, gyro in deg/s). out must outlive the observer.
[[nodiscard]] OnlineObserver onlineTrace(std::ostream& out, std::size_t every);

/// The trace's columns with their units, and what its sidecar FILE.meta.json says about it.
[[nodiscard]] std::vector<CsvColumn> traceColumns();
extern const char* const kTraceNotes;

}  // namespace imucal::app
