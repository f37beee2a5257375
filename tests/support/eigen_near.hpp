#pragma once
// One matrix-near helper that prints expected, actual and their difference.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <sstream>

namespace imucal::test {

template <class A, class B>
::testing::AssertionResult matrixNear(const Eigen::MatrixBase<A>& actual,
                                      const Eigen::MatrixBase<B>& expected, double tol) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    return ::testing::AssertionFailure() << "size mismatch";
  }
  const double err = (actual - expected).template lpNorm<Eigen::Infinity>();
  if (err <= tol) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os << "max |actual - expected| = " << err << " > " << tol << "\nexpected:\n"
     << expected << "\nactual:\n" << actual << "\ndifference:\n" << (actual - expected);
  return ::testing::AssertionFailure() << os.str();
}

}  // namespace imucal::test

#define EXPECT_MATRIX_NEAR(actual, expected, tol) \
  EXPECT_TRUE(::imucal::test::matrixNear((actual), (expected), (tol)))
