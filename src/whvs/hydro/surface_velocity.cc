#include "whvs/hydro/surface_velocity.h"

#include <algorithm>
#include <cmath>

#include "whvs/core/error.h"

namespace whvs {

void SurfaceVelocityOptions::Check() const {
  WHVS_CHECK(g > 0, "velocity.g: must be > 0 m s-2, got ", g);
  WHVS_CHECK(cutoff_hz >= 0, "velocity.cutoff_hz: must be >= 0 Hz (0 = automatic), got ", cutoff_hz);
  WHVS_CHECK(cutoff_fraction > 0 && cutoff_fraction < 1, "velocity.cutoff_fraction: must be in (0, 1), got ",
             cutoff_fraction);
  WHVS_CHECK(filter_order >= 1 && filter_order <= 16, "velocity.filter_order: must be in [1, 16], got ",
             filter_order);
}

void SurfaceVelocityOptions::SetScheme(const std::string& name) {
  if (name == "spectral") {
    time_derivative = TimeDerivative::kSpectral;
    space_derivative = SpaceDerivative::kSpectral;
  } else if (name == "paper") {
    time_derivative = TimeDerivative::kBackward3;
    space_derivative = SpaceDerivative::kCentral2;
  } else {
    WHVS_THROW("--scheme: unknown scheme '", name, "' (expected spectral or paper)");
  }
}

SurfaceVelocity ComputeSurfaceVelocity(const GridRecord& eta_in, const SurfaceVelocityOptions& o) {
  o.Check();
  WHVS_CHECK(eta_in.nt >= 3, "surface velocity: need at least 3 frames of eta, got ", eta_in.nt);
  WHVS_CHECK(eta_in.nx >= 3 && eta_in.ny >= 3, "surface velocity: need a grid of at least 3 x 3 cells, got ",
             eta_in.nx, " x ", eta_in.ny);
  WHVS_CHECK(eta_in.data.size() == size_t(eta_in.nt) * eta_in.frame_size(), "surface velocity: eta has ",
             eta_in.data.size(), " values, expected nt*ny*nx = ", size_t(eta_in.nt) * eta_in.frame_size());
  SurfaceVelocity r;
  r.eta_filled = eta_in;
  r.missing = FillMissing(&r.eta_filled);
  const GridRecord& eta = r.eta_filled;
  const int nt = eta.nt, ny = eta.ny, nx = eta.nx;
  const size_t cells = eta.frame_size();

  if (o.cutoff_hz > 0) {
    r.cutoff_hz = o.cutoff_hz;
  } else {
    r.peak_hz = RecordPeakFrequency(eta);
    r.cutoff_hz = std::max(2.0 / (nt * eta.dt), o.cutoff_fraction * r.peak_hz);
  }
  WHVS_CHECK(r.cutoff_hz < 0.5 / eta.dt, "surface velocity: the time-integral cut-off ", r.cutoff_hz,
             " Hz is not below the Nyquist frequency ", 0.5 / eta.dt, " Hz (record too short: ", nt, " frames)");

  const GridRecord eta_t = TimeDerivativeOf(eta, o.time_derivative);
  // T (Eq. 3) frame by frame; grad eta is recomputed below (cheaper than storing it).
  GridRecord T = eta.SameShape();
#pragma omp parallel
  {
    std::vector<float> gx(cells), gy(cells);
#pragma omp for schedule(dynamic)
    for (int t = 0; t < nt; ++t) {
      SpatialGradient(eta.frame(t), ny, nx, eta.dx, eta.dy, o.space_derivative, gx.data(), gy.data());
      const float* e = eta.frame(t);
      const float* et = eta_t.frame(t);
      float* out = T.frame(t);
      for (size_t c = 0; c < cells; ++c) {
        double v = -o.g * e[c];
        if (o.nonlinear) v += 0.5 * double(et[c]) * et[c] / (1.0 + double(gx[c]) * gx[c] + double(gy[c]) * gy[c]);
        out[c] = float(v);
      }
    }
  }
  const GridRecord phi_s = IntegrateInTime(T, r.cutoff_hz, o.filter_order);
  T = GridRecord();
  r.ux = eta.SameShape();
  r.uy = eta.SameShape();
  r.uz = eta.SameShape();
#pragma omp parallel
  {
    std::vector<float> gx(cells), gy(cells), px(cells), py(cells);
    // Linear theory at z = eta (linear_at_eta): the z = 0 field's derivatives d(U_z)/dx,
    // d(U_z)/dy and div(U_x, U_y) = laplacian(Phi^s) continue it by one Taylor term,
    // d(u, v)/dz = grad w and dw/dz = -div(u, v) (irrotational, incompressible).
    const bool taylor = !o.nonlinear && o.linear_at_eta;
    std::vector<float> wx(taylor ? cells : 0), wy(wx.size()), pxx(wx.size()), pxy(wx.size()), pyx(wx.size()),
        pyy(wx.size());
#pragma omp for schedule(dynamic)
    for (int t = 0; t < nt; ++t) {
      SpatialGradient(eta.frame(t), ny, nx, eta.dx, eta.dy, o.space_derivative, gx.data(), gy.data());
      SpatialGradient(phi_s.frame(t), ny, nx, eta.dx, eta.dy, o.space_derivative, px.data(), py.data());
      if (taylor) {
        SpatialGradient(eta_t.frame(t), ny, nx, eta.dx, eta.dy, o.space_derivative, wx.data(), wy.data());
        SpatialGradient(px.data(), ny, nx, eta.dx, eta.dy, o.space_derivative, pxx.data(), pxy.data());
        SpatialGradient(py.data(), ny, nx, eta.dx, eta.dy, o.space_derivative, pyx.data(), pyy.data());
      }
      const float* e = eta.frame(t);
      const float* et = eta_t.frame(t);
      const uint8_t* m = r.missing.data() + size_t(t) * cells;
      float *ux = r.ux.frame(t), *uy = r.uy.frame(t), *uz = r.uz.frame(t);
      for (size_t c = 0; c < cells; ++c) {
        if (m[c]) {
          ux[c] = uy[c] = uz[c] = NAN;
          continue;
        }
        if (!o.nonlinear) {
          ux[c] = px[c], uy[c] = py[c], uz[c] = et[c];
          if (taylor) ux[c] += e[c] * wx[c], uy[c] += e[c] * wy[c], uz[c] -= e[c] * (pxx[c] + pyy[c]);
          continue;
        }
        const double s2 = double(gx[c]) * gx[c] + double(gy[c]) * gy[c];
        const double w = (et[c] + double(gx[c]) * px[c] + double(gy[c]) * py[c]) / (1 + s2);
        uz[c] = float(w);
        ux[c] = float(px[c] - gx[c] * w);
        uy[c] = float(py[c] - gy[c] * w);
      }
    }
  }
  return r;
}

}  // namespace whvs
