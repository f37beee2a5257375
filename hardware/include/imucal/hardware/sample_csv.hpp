#pragma once
/// Umbrella header for units.hpp, line_parser.hpp and sample_file.hpp; include the one you need.
#include <imucal/hardware/line_parser.hpp>
#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/units.hpp>
