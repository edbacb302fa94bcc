// The null-space objective w(q) of the report (eq. 22-30, plus w4), its value and analytic
// gradient (robin_pin/objective.py).
#pragma once
#include <tuple>

#include "common.hpp"
#include "developed_view.hpp"

namespace robin {

// What objective_kernel computes (the Python binding returns these as a tuple, in order).
struct ObjectiveTerms {
  Matrix points;        // (P, 3) the points' (l, z, h) [m], l in (-pi R, pi R]
  double rho_min;       // their smallest distance from the pipe axis [m] (inf with none)
  Vector w1;            // (m,) point terms per obstacle (eq. 25)
  double w2;            // the height term (eq. 23)
  Vector w3;            // (m,) link terms per obstacle (eq. 27)
  Matrix d2;            // (m, 2 P - 1) squared distances of the points then the links
  Vector gradient;      // (n,) dw/dq (eq. 24, 26, 28, 29), (0,) without Jacobians
  double w4;            // the links' height term
  Vector link_heights;  // (P - 1,) the lowest height of each link above the pipe [m]
};

// w's terms and dw/dq in one pass over the P `origins` (P, 3) in frame 0, the P - 1 links
// and the m obstacles (rows l, z, (r + margin)^2, r^2, their difference, inlet flag; (m, 6)).
// jac (P, 3 or 6, n): the points' frame Jacobians in frame 0 (rows 0-2 read), or count 0
// for no gradient; k2 (P,) the height weights, weight (m, 2 P - 1) w_j k1_i of the points
// then the links; report_form: the penalty d^2 - r^2, else -(r_m^2 - d^2)^2 / (r_m^2 - r^2);
// link_scale 1 or 0 switches w4.
ObjectiveTerms objective_kernel(MatrixIn origins, const Stack3& jac, double radius,
                                double h_star, VectorIn k2, MatrixIn obstacles, MatrixIn weight,
                                bool report_form, double link_scale);

// s^2 = dz^2 + R^2 S(u), u = dl / R (dl wrapped by `period` = 2 pi R), S = sin^2 u where
// cos u >= 0 and 1 behind the branch, and grad(s^2) / 2 in (l, z): (s^2, gl, gz).
std::tuple<double, double, double> inlet_distance2(double dl, double dz, double radius,
                                                   double period);

// k in [0, 1] minimising s^2 on the link (al, az) + k (sl, sz): bracketed on 33 samples,
// refined by safeguarded Newton steps; an end point when it is lower.
double inlet_segment_minimum(double al, double az, double sl, double sz, double radius,
                             double period);

}  // namespace robin
