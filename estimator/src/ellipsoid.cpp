#include <imucal/estimator/ellipsoid.hpp>
