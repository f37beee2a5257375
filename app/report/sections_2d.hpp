#pragma once
// The section of a 2D file (the lab's Part 3: two axes of a sensor turned in one plane; see
// app/offline/plane2d.hpp for which columns): the two-step and conic fits as a table, the points
// before and after with the circle of radius R, and the norm before and after over time.
#include <string>

#include "sections.hpp"

namespace imucal::app::report {

[[nodiscard]] Result<Section, std::string> planeSection(const std::string& path, const std::string& prefix,
                                                        const ReportOptions& options);

}  // namespace imucal::app::report
