#include "solver/transfer/GridToParticle.h"

#include <stdexcept>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/MacStencil.h"
#include "solver/grid/ParallelLoops.h"

namespace nbflip {

void gridToParticlesFlip(const MacGrid& newVelocity, const MacGrid& oldVelocity, double flipRatio,
                         Particles& particles) {
  if (newVelocity.geometry() != oldVelocity.geometry())
    throw std::invalid_argument("gridToParticlesFlip: the new and old grids differ");
  const MacLayout layout(newVelocity.geometry());
  // u_new at the particle is also the next substep's trace's first stage (the velocity at the
  // particle, through the same grid): kept, so that the trace samples twice instead of three
  // times.
  resizeWithHeadroom(particles.sampledVelocity, particles.size());
  forEachIndex(
      particles.size(),
      [&](std::size_t p) {
        {
          const Vec3d x = particles.position[p].cast<double>();
          const MacStencil st(layout, x);  // both grids share their samples, hence the stencil
          const Vec3d uNew = st.sample(layout, newVelocity);
          const Vec3d uOld = st.sample(layout, oldVelocity);
          const Vec3d flip = particles.velocity[p].cast<double>() + uNew - uOld;
          particles.velocity[p] = (flipRatio * flip + (1.0 - flipRatio) * uNew).cast<float>();
          particles.sampledVelocity[p] = uNew.cast<float>();  // float blends: exact
        }
      },
      4096);
}

void gridToParticlesApic(const MacGrid& newVelocity, Particles& particles) {
  // Its value loop is not MacStencil::sample's arithmetic: no sampled velocity for the trace.
  particles.sampledVelocity.clear();
  const double h = newVelocity.geometry().h;
  forEachIndex(
      particles.size(),
      [&](std::size_t p) {
        {
          const Vec3d x = particles.position[p].cast<double>();
          Vec3d v;
          Mat3d c;
          for (int a = 0; a < 3; ++a) {
            const auto& f = newVelocity[a];
            const TrilinearStencil s = f.stencil(x);
            const int is[2] = {s.i0, s.i1};
            const int js[2] = {s.j0, s.j1};
            const int ks[2] = {s.k0, s.k1};
            const double wx[2] = {1.0 - s.fx, s.fx}, gx[2] = {-1.0 / h, 1.0 / h};
            const double wy[2] = {1.0 - s.fy, s.fy}, gy[2] = {-1.0 / h, 1.0 / h};
            const double wz[2] = {1.0 - s.fz, s.fz}, gz[2] = {-1.0 / h, 1.0 / h};
            double value = 0.0;
            Vec3d grad = Vec3d::Zero();
            for (int dk = 0; dk < 2; ++dk)
              for (int dj = 0; dj < 2; ++dj)
                for (int di = 0; di < 2; ++di) {
                  const double u = f(is[di], js[dj], ks[dk]);
                  value += wx[di] * wy[dj] * wz[dk] * u;
                  // Gradient of the trilinear weight; zero along an axis clamped at the border.
                  grad.x() += (s.i0 != s.i1 ? gx[di] : 0.0) * wy[dj] * wz[dk] * u;
                  grad.y() += wx[di] * (s.j0 != s.j1 ? gy[dj] : 0.0) * wz[dk] * u;
                  grad.z() += wx[di] * wy[dj] * (s.k0 != s.k1 ? gz[dk] : 0.0) * u;
                }
            v[a] = value;
            c.row(a) = grad.transpose();
          }
          particles.velocity[p] = v.cast<float>();
          particles.affine[p] = c.cast<float>();
        }
      },
      4096);
}

}  // namespace nbflip
