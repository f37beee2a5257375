#pragma once
/// Why a batch fit could not produce a calibration. Numerical outcomes, not bugs: every fit
/// returns Result<..., FitError> and never a garbage estimate.
#include <string>

namespace imucal {

struct FitError {
  enum class Code {
    too_few_samples,  ///< fewer samples than the model has parameters (or than it needs)
    non_finite,       ///< a NaN or Inf among the inputs
    planar,           ///< the samples lie (nearly) in a plane or on a line
    clustered,        ///< the samples cover too small a part of the surface to fix the model
    not_an_ellipsoid, ///< the fitted quadric is not an ellipsoid (or ellipse)
    no_convergence,   ///< the iteration did not converge
    invalid_options,  ///< an option is out of range
  };
  Code code;
  std::string message;
};

[[nodiscard]] inline const char* name(FitError::Code c) {
  switch (c) {
    case FitError::Code::too_few_samples: return "too few samples";
    case FitError::Code::non_finite: return "non-finite input";
    case FitError::Code::planar: return "samples are planar";
    case FitError::Code::clustered: return "samples are clustered";
    case FitError::Code::not_an_ellipsoid: return "not an ellipsoid";
    case FitError::Code::no_convergence: return "no convergence";
    case FitError::Code::invalid_options: return "invalid options";
  }
  return "unknown";
}

}  // namespace imucal
