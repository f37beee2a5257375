#pragma once
// The lab's Part 6 question "do your scale factors change with speed?": K of each rotation
// against its peak rate, per axis, with its standard deviation (issue 20, item 5). Drawn by
// `imucal report --angle` and `imucal gyro scale --plot DIR`.
#include <imucal/estimator/gyro_characterisation.hpp>

#include <string>

#include "plot.hpp"

namespace imucal::app::report {

[[nodiscard]] Figure scaleSpeedFigure(const std::string& prefix, const GyroScale& r);

}  // namespace imucal::app::report
