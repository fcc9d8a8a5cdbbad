#include "liwo/core/lm_solver.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace liwo {
namespace {

constexpr int ambientSize(int block) {
  return block == static_cast<int>(LmBlock::kQb) || block == static_cast<int>(LmBlock::kQe) ? 4 : 3;
}

const double* blockPtr(const StateBlocks& b, const StateBlocks& e, int k) {
  const StateBlocks& s = k < 5 ? b : e;
  switch (k % 5) {
    case 0:
      return s.p;
    case 1:
      return s.q;
    case 2:
      return s.v;
    case 3:
      return s.ba;
    default:
      return s.bg;
  }
}

// x ⊕ dx over the free blocks; quaternions through the manifold both backends use.
void plus(const StateBlocks& b, const StateBlocks& e, const Vector30d& dx, const std::array<bool, 10>& is_free,
          StateBlocks& b_out, StateBlocks& e_out) {
  b_out = b;
  e_out = e;
  static const RightQuaternionManifold kManifold;
  for (int k = 0; k < 10; ++k) {
    if (!is_free[static_cast<std::size_t>(k)]) continue;
    const double* x = blockPtr(b, e, k);
    auto* out = const_cast<double*>(blockPtr(b_out, e_out, k));
    if (ambientSize(k) == 4) {
      kManifold.Plus(x, dx.data() + 3 * k, out);
    } else {
      for (int c = 0; c < 3; ++c) out[c] = x[c] + dx[3 * k + c];
    }
  }
}

}  // namespace

LmProblem::LmProblem() {
  reserveRows(32);
}

void LmProblem::clear() {
  num_res_ = 0;
  constant_.fill(false);
  used_.fill(false);
}

void LmProblem::add(const ceres::CostFunction* fn, const ceres::LossFunction* loss,
                    std::initializer_list<LmBlock> blocks) {
  if (num_res_ >= kMaxResidualBlocks || blocks.size() > 10) throw std::logic_error("LmProblem: too many blocks");
  Residual& r = res_[static_cast<std::size_t>(num_res_++)];
  r.cost = fn;
  r.loss = loss;
  r.num_blocks = 0;
  for (const LmBlock b : blocks) {
    r.blocks[static_cast<std::size_t>(r.num_blocks++)] = b;
    used_[static_cast<std::size_t>(b)] = true;
  }
}

void LmProblem::setConstant(LmBlock b) {
  constant_[static_cast<std::size_t>(b)] = true;
}

bool LmProblem::isFree(LmBlock b) const {
  const auto k = static_cast<std::size_t>(b);
  return used_[k] && !constant_[k];
}

std::array<bool, 10> LmProblem::freeBlocks() const {
  std::array<bool, 10> out{};
  for (int k = 0; k < 10; ++k) out[static_cast<std::size_t>(k)] = isFree(static_cast<LmBlock>(k));
  return out;
}

void LmProblem::reserveRows(std::size_t rows) {
  if (rows <= rows_capacity_) return;
  r_.resize(rows);
  for (std::vector<double>& j : jac_) j.resize(4 * rows);
  rows_capacity_ = rows;
}

void LmProblem::ensureRows(std::size_t rows) {
  if (rows <= rows_capacity_) return;
  ++growths_;
  reserveRows(std::max(rows, 2 * rows_capacity_));
}

bool LmProblem::evaluate(const StateBlocks& b, const StateBlocks& e, Matrix30d* H, Vector30d* g, double& total) {
  total = 0.0;
  const bool want_jac = H != nullptr;
  if (want_jac) {
    H->setZero();
    g->setZero();
  }
  for (int ri = 0; ri < num_res_; ++ri) {
    const Residual& rb = res_[static_cast<std::size_t>(ri)];
    const auto m = static_cast<std::size_t>(rb.cost->num_residuals());
    ensureRows(m);
    const double* params[10];
    double* jacs[10];
    std::array<int, kLmDim> dims{};   // tangent index of each compact column
    std::array<int, 10> jac_block{};  // parameter position of each free block, in column order
    int k = 0, nj = 0;
    for (int j = 0; j < rb.num_blocks; ++j) {
      const int blk = static_cast<int>(rb.blocks[static_cast<std::size_t>(j)]);
      params[j] = blockPtr(b, e, blk);
      jacs[j] = nullptr;
      if (want_jac && isFree(rb.blocks[static_cast<std::size_t>(j)])) {
        jacs[j] = jac_[static_cast<std::size_t>(j)].data();
        jac_block[static_cast<std::size_t>(nj++)] = j;
        for (int c = 0; c < 3; ++c) dims[static_cast<std::size_t>(k++)] = 3 * blk + c;
      }
    }
    double* r = r_.data();
    if (!rb.cost->Evaluate(params, r, nj > 0 ? jacs : nullptr)) return false;
    double sq = 0.0;
    for (std::size_t i = 0; i < m; ++i) sq += r[i] * r[i];
    if (!std::isfinite(sq)) return false;
    if (rb.loss == nullptr) {
      total += 0.5 * sq;
    } else {
      double rho[3];
      rb.loss->Evaluate(sq, rho);
      total += 0.5 * rho[0];
      if (nj > 0) {  // Ceres' Corrector (see the header)
        const double sqrt_rho1 = std::sqrt(rho[1]);
        double alpha_sq = 0.0, residual_scaling = sqrt_rho1;
        if (sq > 0.0 && rho[2] > 0.0) {
          const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * sq * rho[2] / rho[1]);
          residual_scaling = sqrt_rho1 / (1.0 - alpha);
          alpha_sq = alpha / sq;
        }
        for (int jj = 0; jj < nj; ++jj) {
          const int j = jac_block[static_cast<std::size_t>(jj)];
          const int amb = ambientSize(static_cast<int>(rb.blocks[static_cast<std::size_t>(j)]));
          double* J = jacs[j];
          for (int c = 0; c < amb; ++c) {
            double rtj = 0.0;
            for (std::size_t i = 0; i < m; ++i) rtj += r[i] * J[i * amb + c];
            for (std::size_t i = 0; i < m; ++i)
              J[i * amb + c] = sqrt_rho1 * (J[i * amb + c] - alpha_sq * r[i] * rtj);
          }
        }
        for (std::size_t i = 0; i < m; ++i) r[i] *= residual_scaling;
      }
    }
    if (nj == 0) continue;
    // H, g over the compact columns of this block: row by row, lower triangle, then scattered.
    Eigen::Matrix<double, kLmDim, kLmDim> Hc;
    Hc.topLeftCorner(k, k).setZero();
    std::array<double, kLmDim> gc{};
    std::array<double, kLmDim> row{};
    for (std::size_t i = 0; i < m; ++i) {
      int col = 0;
      for (int jj = 0; jj < nj; ++jj) {
        const int j = jac_block[static_cast<std::size_t>(jj)];
        const int amb = ambientSize(static_cast<int>(rb.blocks[static_cast<std::size_t>(j)]));
        const double* J = jacs[j] + i * static_cast<std::size_t>(amb);
        for (int c = 0; c < 3; ++c) row[static_cast<std::size_t>(col++)] = J[c];  // PlusJacobian [I3; 0]
      }
      const double ri_ = r[i];
      for (int a = 0; a < k; ++a) {
        const double ra = row[static_cast<std::size_t>(a)];
        gc[static_cast<std::size_t>(a)] += ra * ri_;
        for (int c = 0; c <= a; ++c) Hc(a, c) += ra * row[static_cast<std::size_t>(c)];
      }
    }
    for (int a = 0; a < k; ++a) {
      const int da = dims[static_cast<std::size_t>(a)];
      (*g)(da) += gc[static_cast<std::size_t>(a)];
      for (int c = 0; c <= a; ++c) {
        const int dc = dims[static_cast<std::size_t>(c)];
        (*H)(da, dc) += Hc(a, c);
        if (da != dc) (*H)(dc, da) += Hc(a, c);
      }
    }
  }
  return std::isfinite(total);
}

bool LmProblem::linearize(const StateBlocks& b, const StateBlocks& e, Matrix30d& H, Vector30d& g, double& total) {
  return evaluate(b, e, &H, &g, total);
}

bool LmProblem::cost(const StateBlocks& b, const StateBlocks& e, double& total) {
  return evaluate(b, e, nullptr, nullptr, total);
}

LmSummary LmProblem::solve(StateBlocks& b, StateBlocks& e, const LmOptions& o) {
  LmSummary s;
  const std::array<bool, 10> is_free = freeBlocks();
  Matrix30d H;
  Vector30d g;
  double cur_cost = 0.0;
  if (!linearize(b, e, H, g, cur_cost)) {
    s.failed = true;
    return s;
  }
  s.initial_cost = s.final_cost = cur_cost;
  const auto budgetHit = [&] { return o.clock && *o.clock && o.deadline_ns > 0 && (*o.clock)() > o.deadline_ns; };
  const auto gradientConverged = [&] { return g.cwiseAbs().maxCoeff() <= o.gradient_tolerance; };
  if (budgetHit()) {  // Ceres calls the callbacks after iteration 0 too
    s.budget_hit = true;
    return s;
  }
  if (gradientConverged()) {
    s.converged = true;
    return s;
  }
  double radius = o.initial_trust_region_radius, decrease_factor = 2.0;
  StateBlocks b_new, e_new;
  while (s.iterations < o.max_iterations) {
    ++s.iterations;
    // Jacobi scaling, then (J_s^T J_s + diag(J_s^T J_s) / radius) dz = -J_s^T r, dx = S dz.
    Vector30d scale = Vector30d::Zero();
    for (int i = 0; i < kLmDim; ++i)
      if (is_free[static_cast<std::size_t>(i / 3)]) scale(i) = 1.0 / (1.0 + std::sqrt(H(i, i)));
    Matrix30d A = scale.asDiagonal() * H * scale.asDiagonal();
    Vector30d rhs = -scale.cwiseProduct(g);
    for (int i = 0; i < kLmDim; ++i) {
      if (is_free[static_cast<std::size_t>(i / 3)]) {
        A(i, i) += std::clamp(A(i, i), o.min_lm_diagonal, o.max_lm_diagonal) / radius;
      } else {  // decoupled: the step is zero there
        A.row(i).setZero();
        A.col(i).setZero();
        A(i, i) = 1.0;
        rhs(i) = 0.0;
      }
    }
    const Vector30d dx = scale.cwiseProduct(A.ldlt().solve(rhs));
    bool success = false;
    if (dx.allFinite()) {
      double x_norm2 = 0.0;
      for (int k = 0; k < 10; ++k) {
        if (!is_free[static_cast<std::size_t>(k)]) continue;
        const double* x = blockPtr(b, e, k);
        for (int c = 0; c < ambientSize(k); ++c) x_norm2 += x[c] * x[c];
      }
      const double x_norm = std::sqrt(x_norm2);
      if (dx.norm() <= o.parameter_tolerance * (x_norm + o.parameter_tolerance)) {
        s.converged = true;
        break;
      }
      const double model_decrease = -(g.dot(dx) + 0.5 * dx.dot(H * dx));
      plus(b, e, dx, is_free, b_new, e_new);
      double new_cost = 0.0;
      if (cost(b_new, e_new, new_cost)) {
        const double decrease = cur_cost - new_cost;
        if (std::abs(decrease) <= o.function_tolerance * cur_cost) {
          s.converged = true;
          break;
        }
        const double rho = model_decrease > 0.0 ? decrease / model_decrease : -1.0;
        if (rho > o.min_relative_decrease) {
          Matrix30d H_new;
          Vector30d g_new;
          double relinearized_cost = 0.0;
          if (linearize(b_new, e_new, H_new, g_new, relinearized_cost)) {
            b = b_new;
            e = e_new;
            H = H_new;
            g = g_new;
            cur_cost = relinearized_cost;
            ++s.successful_steps;
            success = true;
            const double t = 2.0 * rho - 1.0;
            radius = std::min(o.max_trust_region_radius, radius / std::max(1.0 / 3.0, 1.0 - t * t * t));
            decrease_factor = 2.0;
          }
        }
      }
    }
    if (!success) {
      radius /= decrease_factor;
      decrease_factor *= 2.0;
      if (radius < o.min_trust_region_radius) {
        s.converged = true;
        break;
      }
    }
    if (budgetHit()) {
      s.budget_hit = true;
      break;
    }
    if (success && gradientConverged()) {
      s.converged = true;
      break;
    }
  }
  s.final_cost = cur_cost;
  return s;
}

bool endPoseCovariance(const Matrix30d& H, const std::array<bool, 10>& free_blocks,
                       Eigen::Matrix<double, 6, 6>* covariance) {
  constexpr int kPe = 3 * static_cast<int>(LmBlock::kPe);
  if (!free_blocks[static_cast<std::size_t>(LmBlock::kPe)] || !free_blocks[static_cast<std::size_t>(LmBlock::kQe)])
    return false;
  Matrix30d A = H;
  for (int i = 0; i < kLmDim; ++i) {
    if (free_blocks[static_cast<std::size_t>(i / 3)]) continue;
    A.row(i).setZero();
    A.col(i).setZero();
    A(i, i) = 1.0;
  }
  const Eigen::LDLT<Matrix30d> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  const Matrix30d P = ldlt.solve(Matrix30d::Identity());
  if (!P.allFinite()) return false;
  *covariance = P.block<6, 6>(kPe, kPe);
  return true;
}

}  // namespace liwo
