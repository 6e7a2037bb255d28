// vddo's controller in a plain C++ program: the spec (JSON from vddo.load_controller(...).spec())
// and a CSV of states (one row per tick: q (nq values), then v (nv)); prints one row of τ (nv)
// [N·m] per tick to stdout, "incomputable" where the law is, and the time per tick to stderr.
#include <vddo/controller.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

int main(int argc, char **argv) {
  if (argc != 3) {
    std::cerr << "usage: " << argv[0] << " spec.json states.csv\n";
    return 2;
  }
  try {
    vddo::Controller c = vddo::Controller::from_file(argv[1]);
    std::ifstream f(argv[2]);
    if (!f) throw vddo::Error(std::string("cannot read ") + argv[2]);
    const int nq = c.nq(), nv = c.nv();
    Eigen::VectorXd q(nq), v(nv), tau(nv);
    std::vector<double> us;
    std::string line;
    while (std::getline(f, line)) {
      std::replace(line.begin(), line.end(), ',', ' ');
      std::istringstream row(line);
      for (int i = 0; i < nq; ++i) row >> q[i];
      for (int i = 0; i < nv; ++i) row >> v[i];
      if (!row)
        throw vddo::Error("a row of " + std::string(argv[2]) + " has fewer than nq + nv values");
      const auto t0 = std::chrono::steady_clock::now();
      try {
        c.compute(q, v, tau);  // one control tick
      } catch (const vddo::Incomputable &) {
        std::printf("incomputable\n");
        continue;
      }
      us.push_back(
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
      for (int i = 0; i < nv; ++i) std::printf(i ? ",%.17g" : "%.17g", tau[i]);
      std::printf("\n");
    }
    if (!us.empty()) {
      std::nth_element(us.begin(), us.begin() + us.size() / 2, us.end());
      std::cerr << us.size() << " ticks, median " << us[us.size() / 2] << " us per tick\n";
    }
  } catch (const std::exception &e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
