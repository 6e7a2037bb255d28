// RK4 on the configuration manifold (vddo.dynamics.rk4): the stages every loop uses, and Rk4,
// one step of the free forward dynamics under a held torque.
#pragma once

#include "pin_calls.hpp"

namespace vddo_core {

// One RK4 step on the configuration manifold under a held torque, the twin of
// vddo.dynamics.rk4.rk4_step: q_i = q ⊕ c_i h v_i (a sum where the model is a vector space),
// A(q, v, a) writes q̈; a known first-stage q̈ may be handed in. The stage storage is kept.
struct Rk4Stages {
  VectorXd a1, a2, a3, a4, v2, v3, v4, q2, q3, q4, qn, dq;

  void resize(int nq, int nv) {
    for (VectorXd *w : {&a1, &a2, &a3, &a4, &v2, &v3, &v4, &dq}) w->setZero(nv);
    for (VectorXd *w : {&q2, &q3, &q4, &qn}) w->setZero(nq);
  }

  static void integrate(const pin::Model &m, bool vector, const VectorXd &q, const VectorXd &d,
                        VectorXd &out) {
    if (vector)
      out.noalias() = q + d;
    else
      pin::integrate(m, q, d, out);
  }

  template <class Accel>
  void step(const pin::Model &m, bool vector, VectorXd &q, VectorXd &v, double h, Accel A,
            const VectorXd *first = nullptr) {
    if (first)
      a1 = *first;
    else
      A(q, v, a1);
    v2.noalias() = v + (0.5 * h) * a1;
    dq.noalias() = (0.5 * h) * v;
    integrate(m, vector, q, dq, q2);
    A(q2, v2, a2);
    v3.noalias() = v + (0.5 * h) * a2;
    dq.noalias() = (0.5 * h) * v2;
    integrate(m, vector, q, dq, q3);
    A(q3, v3, a3);
    v4.noalias() = v + h * a3;
    dq.noalias() = h * v3;
    integrate(m, vector, q, dq, q4);
    A(q4, v4, a4);
    dq.noalias() = (h / 6.0) * (v + 2.0 * (v2 + v3) + v4);
    integrate(m, vector, q, dq, qn);
    v.noalias() += (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4);
    q.swap(qn);
  }
};

// One RK4 step of q̈ = aba(q, v, τ) under a held τ (ZOH), its own Data: the Python loop's step
// for a Held torque on a quiet plant.
class Rk4 {
 public:
  explicit Rk4(ModelPtr model) : model_ptr_(need_model(model)), model_(*model_ptr_), data_(model_) {
    work_.resize(model_.nq, model_.nv);
  }

  std::tuple<VectorXd, VectorXd> step(const Eigen::Ref<const VectorXd> &q,
                                      const Eigen::Ref<const VectorXd> &v,
                                      const Eigen::Ref<const VectorXd> &tau, double h) {
    const int nq = model_.nq, nv = model_.nv;
    if (q.size() != nq || v.size() != nv || tau.size() != nv)
      throw std::invalid_argument("Rk4.step: q, v, tau sizes");
    VectorXd qn = q, vn = v;
    work_.step(model_, false, qn, vn, h, [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) {
      a = lib::aba(model_, data_, qq, vv, tau);
    });
    return {qn, vn};
  }

 private:
  ModelPtr model_ptr_;
  const pin::Model &model_;
  pin::Data data_;
  Rk4Stages work_;
};

}  // namespace vddo_core
