// Baseline for benches/benches/kinematics.rs: Pinocchio's C++ time for the
// same work (forwardKinematics + one frame Jacobian in LOCAL, and the frame
// velocity), built against the `pin` wheel's headers and libraries. The wheel ships no
// urdfdom headers, so run.sh parses the URDFs with Pinocchio in Python and
// hands the models over in Pinocchio's binary serialization.
// Run with benches/pinocchio/run.sh.
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

namespace pin = pinocchio;

static double bench(const char* label, const std::string& model_file, const std::string& frame, int mode) {
  pin::Model model;
  model.loadFromBinary(model_file);  // written by run.sh from the URDF with Pinocchio's parser
  pin::Data data(model);
  const auto fid = model.getFrameId(frame);
  const int n = 512;
  std::vector<Eigen::VectorXd> qs, vs;
  std::srand(1);
  for (int i = 0; i < n; ++i) {
    qs.push_back(pin::randomConfiguration(model, -Eigen::VectorXd::Ones(model.nq), Eigen::VectorXd::Ones(model.nq)));
    vs.push_back(Eigen::VectorXd::Random(model.nv));
  }
  pin::Data::Matrix6x J(6, model.nv);
  double best = 1e30;
  volatile double sink = 0;
  for (int rep = 0; rep < 20; ++rep) {
    const int iters = 20000;
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < iters; ++k) {
      const auto& q = qs[k % n];
      if (mode == 2) {
        pin::crba(model, data, q);
        const auto& b = pin::nonLinearEffects(model, data, q, vs[k % n]);
        sink = sink + data.M(0, 0) + b[0];
      } else if (mode == 1) {
        pin::forwardKinematics(model, data, q, vs[k % n]);
        pin::Motion v = pin::getFrameVelocity(model, data, fid, pin::LOCAL);
        sink = sink + v.linear()[0];
      } else {
        pin::forwardKinematics(model, data, q);
        J.setZero();
        pin::computeFrameJacobian(model, data, q, fid, pin::LOCAL, J);
        sink = sink + J(0, 0);
      }
    }
    auto t1 = std::chrono::steady_clock::now();
    double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / iters;
    if (ns < best) best = ns;
  }
  std::printf("%-44s %8.1f ns\n", label, best);
  return best;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s SOLO12_MODEL PANDA_MODEL (pinocchio binary models)\n", argv[0]);
    return 2;
  }
  bench("pinocchio solo12 FK + LOCAL frame Jacobian", argv[1], "FL_FOOT", 0);
  bench("pinocchio panda FK + LOCAL frame Jacobian", argv[2], "panda_hand_tcp", 0);
  bench("pinocchio solo12 FK(q, v) + frame velocity", argv[1], "FL_FOOT", 1);
  bench("pinocchio panda FK(q, v) + frame velocity", argv[2], "panda_hand_tcp", 1);
  bench("pinocchio solo12 crba + nonLinearEffects", argv[1], "FL_FOOT", 2);
  bench("pinocchio panda crba + nonLinearEffects", argv[2], "panda_hand_tcp", 2);
  return 0;
}
