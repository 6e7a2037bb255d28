// vddo::Controller (include/vddo/controller.hpp): the core's TaskController or
// JointPhaseController made from the JSON of vddo/control/spec_json.py, on a model rebuilt from
// the URDF as vddo built it (its free-flyer root welded, its locked joints reduced away, its
// inertias and armature as vddo had them) and checked against M(q_default) written with it.
#include "vddo/controller.hpp"

#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <fstream>
#include <map>
#include <sstream>

#include "../coordinates_controller.hpp"
#include "../joint_controller.hpp"
#include "../plant_dynamics.hpp"
#include "spec_json.hpp"

namespace vddo {

using namespace vddo_core;
namespace sj = vddo_core::spec_json;
namespace js = boost::json;

namespace {

// neutral configuration with the named 1-DOF joints at their values (a continuous joint's
// (cos, sin) from its angle), the reference of the reduction (vddo.model.resources)
Eigen::VectorXd lock_reference(const pin::Model &m, const std::map<std::string, double> &locked,
                               std::vector<pin::JointIndex> &ids) {
  Eigen::VectorXd q = pin::neutral(m);
  for (const auto &[name, value] : locked) {
    if (!m.existJointName(name)) throw Error("the model has no joint '" + name + "' to lock");
    const pin::JointIndex j = m.getJointId(name);
    const int iq = m.idx_qs[j];
    if (m.nqs[j] == 2 && m.nvs[j] == 1)
      q[iq] = std::cos(value), q[iq + 1] = std::sin(value);
    else if (m.nqs[j] == 1)
      q[iq] = value;
    else
      throw Error("only 1-DOF joints are locked at a value; '" + name + "' has nq > 1");
    ids.push_back(j);
  }
  return q;
}

ModelPtr build_model(const js::value &v, const std::string &base_dir) {
  sj::Obj o(v, "model");
  std::string urdf = o.str("urdf");
  if (!urdf.empty() && urdf[0] != '/') urdf = base_dir + "/" + urdf;
  const bool free_flyer = o.boolean("free_flyer"), mimic = o.boolean("mimic");
  pin::Model m;
  if (free_flyer)
    pin::urdf::buildModel(urdf, pin::JointModelFreeFlyer(), m, false, mimic);
  else
    pin::urdf::buildModel(urdf, m, false, mimic);
  if (!o.at("base_pose").is_null()) {  // the free-flyer root welded at the pose
    const Eigen::VectorXd pose = o.vec("base_pose");
    if (pose.size() != 7 || m.njoints < 2 || m.nqs[1] != 7) throw Error("model.base_pose");
    Eigen::VectorXd q = pin::neutral(m);
    q.head(7) = pose;
    m = pin::buildReducedModel(m, std::vector<pin::JointIndex>{1}, q);
  }
  std::map<std::string, double> locked;
  {
    const js::value &lv = o.at("locked_joints");
    if (!lv.is_object()) throw Error("model.locked_joints: expected an object");
    for (const auto &kv : lv.as_object())
      locked[std::string(kv.key())] = sj::Obj::number(kv.value(), "model.locked_joints");
  }
  if (!locked.empty()) {
    std::vector<pin::JointIndex> ids;
    const Eigen::VectorXd q = lock_reference(m, locked, ids);
    m = pin::buildReducedModel(m, ids, q);
  }
  if (o.integer("nq") != m.nq || o.integer("nv") != m.nv)
    throw Error("the model from " + urdf + " has nq = " + std::to_string(m.nq) +
                ", nv = " + std::to_string(m.nv) + ", not the spec's");
  const js::array &frames = o.arr("frames");
  if (frames.size() != m.frames.size()) throw Error("the model's frames differ from the spec's");
  for (size_t i = 0; i < frames.size(); ++i)
    if (!frames[i].is_string() || frames[i].as_string() != m.frames[i].name)
      throw Error("frame " + std::to_string(i) + " is '" + m.frames[i].name + "', not the spec's");
  const Eigen::MatrixXd Y = o.mat("inertias");  // m, c (3), I_c (xx, xy, yy, xz, yz, zz)
  if (Y.rows() != m.njoints || Y.cols() != 10) throw Error("model.inertias: njoints × 10");
  for (int j = 0; j < m.njoints; ++j) {
    Eigen::Matrix3d I;
    I << Y(j, 4), Y(j, 5), Y(j, 7), Y(j, 5), Y(j, 6), Y(j, 8), Y(j, 7), Y(j, 8), Y(j, 9);
    m.inertias[j] = pin::Inertia(Y(j, 0), Y.row(j).segment<3>(1).transpose(), I);
  }
  const Eigen::VectorXd arm = o.vec("armature");
  if (arm.size() != m.nv) throw Error("model.armature: nv entries");
  m.armature = arm;
  sj::Obj chk(o.at("check"), "model.check");
  const Eigen::VectorXd q = chk.vec("q");
  const Eigen::MatrixXd M_ref = chk.mat("M");
  chk.done();
  o.done();
  if (q.size() != m.nq || M_ref.rows() != m.nv || M_ref.cols() != m.nv)
    throw Error("model.check: q (nq) and M (nv × nv)");
  pin::Data d(m);
  pin::crba(m, d, q, pin::Convention::LOCAL);
  d.M.triangularView<Eigen::StrictlyLower>() =
      d.M.transpose().triangularView<Eigen::StrictlyLower>();
  const double diff = (d.M - M_ref).cwiseAbs().maxCoeff(), scale = M_ref.cwiseAbs().maxCoeff();
  if (!(diff <= 1e-9 * scale)) {
    std::ostringstream s;
    s << "the model built from " << urdf << " is not the one the spec was written for: M at "
      << "q_default differs by " << diff << " (max |M| " << scale << ")";
    throw Error(s.str());
  }
  return std::make_shared<const pin::Model>(std::move(m));
}

}  // namespace

struct Controller::Impl {
  ModelPtr model;
  std::unique_ptr<vddo_core::Controller> ctrl;
  double dt = 0;
  Eigen::VectorXd q, v, tau;
  std::vector<LogColumn> cols;
  std::vector<std::vector<double>> logs;
  std::vector<double *> L;
};

Controller::Controller(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Controller::Controller(Controller &&) noexcept = default;
Controller &Controller::operator=(Controller &&) noexcept = default;
Controller::~Controller() = default;

Controller Controller::from_json(const std::string &text, const std::string &base_dir) {
  auto im = std::make_unique<Impl>();
  try {
    const js::value doc = sj::parse(text);
    sj::Obj o(doc, "spec");
    if (o.str("format") != "vddo-controller" || o.integer("version") != 1)
      throw Error("not a vddo-controller spec of version 1");
    const std::string kind = o.str("kind");
    im->dt = o.num("dt");
    const bool vector_space = o.boolean("vector_space");
    im->model = build_model(o.at("model"), base_dir);
    if (kind == "task") {
      TaskControllerSpec s = sj::task_controller(o.at("controller"), "controller");
      s.model = im->model;
      im->ctrl = make_task_controller(s, *im->model, vector_space);
    } else if (kind == "joint") {
      JointControllerSpec s = sj::joint_controller(o.at("controller"), "controller");
      s.model = im->model;
      im->ctrl = std::make_unique<JointPhaseController>(s);
    } else {
      throw Error("spec.kind: '" + kind + "' is none of task, joint");
    }
    o.done();
  } catch (const Error &) {
    throw;
  } catch (const std::exception &e) {  // the spec reader's and the parts' own checks
    throw Error(e.what());
  }
  const int nv = im->model->nv;
  im->q.setZero(im->model->nq), im->v.setZero(nv), im->tau.setZero(nv);
  im->cols = im->ctrl->log_columns();
  for (const LogColumn &c : im->cols) im->logs.emplace_back(c.width, NAN);
  for (auto &l : im->logs) im->L.push_back(l.data());
  im->ctrl->reset();
  return Controller(std::move(im));
}

Controller Controller::from_file(const std::string &path) {
  std::ifstream f(path);
  if (!f) throw Error("cannot read " + path);
  std::stringstream s;
  s << f.rdbuf();
  const size_t slash = path.find_last_of('/');
  return from_json(s.str(), slash == std::string::npos ? "." : path.substr(0, slash));
}

void Controller::compute(const Eigen::Ref<const Eigen::VectorXd> &q,
                         const Eigen::Ref<const Eigen::VectorXd> &v,
                         Eigen::Ref<Eigen::VectorXd> tau) {
  Impl &im = *impl_;
  if (q.size() != im.q.size() || v.size() != im.v.size() || tau.size() != im.v.size())
    throw Error("compute: q has nq entries, v and tau nv");
  im.q = q, im.v = v;
  const Outcome o = im.ctrl->compute(im.q, im.v, im.tau);
  if (o == Outcome::incomputable) throw Incomputable("the law is incomputable at this state");
  if (o == Outcome::refused) throw Error("the task snapshot refused this state");
  im.ctrl->commit();
  if (!im.ctrl->log(im.L.data(), 0)) throw Error("the task snapshot refused the measured state");
  tau = im.tau;
}

void Controller::reset() { impl_->ctrl->reset(); }
int Controller::nq() const { return impl_->model->nq; }
int Controller::nv() const { return impl_->model->nv; }
double Controller::dt() const { return impl_->dt; }
bool Controller::sampled() const { return impl_->ctrl->sampled(); }

Eigen::Map<const Eigen::VectorXd> Controller::quantity(const std::string &name) const {
  for (size_t i = 0; i < impl_->cols.size(); ++i)
    if (name == impl_->cols[i].name)
      return {impl_->logs[i].data(), static_cast<Eigen::Index>(impl_->logs[i].size())};
  throw Error("this controller logs no '" + name + "'");
}

}  // namespace vddo
