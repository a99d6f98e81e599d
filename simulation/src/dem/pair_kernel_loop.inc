// The loop of hertz_mindlin_batch(), included once per instruction set (pair_kernel_*.cpp):
// the same source, so the same operations in the same order; only the vector width differs.
// In scope: kc, dt, b, count.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC ivdep
#endif
  for (std::size_t q = 0; q < count; ++q) {
    const double dist = std::sqrt(b.r2[q]);
    const double ri = b.ri[q], rj = b.rj[q];
    const double delta = (ri + rj) - dist;
    const double inv_dist = 1 / dist;
    const double n0 = b.dx[q] * inv_dist, n1 = b.dy[q] * inv_dist, n2 = b.dz[q] * inv_dist;
    const double ci = ri - 0.5 * delta, cj = rj - 0.5 * delta;
    const double wr0 = ci * b.wix[q] + cj * b.wjx[q], wr1 = ci * b.wiy[q] + cj * b.wjy[q],
                 wr2 = ci * b.wiz[q] + cj * b.wjz[q];
    const double r_eff = ri * rj / (ri + rj);
    const double m_eff = b.mi[q] * b.mj[q] / (b.mi[q] + b.mj[q]);
    const double v0 = b.vx[q], v1 = b.vy[q], v2 = b.vz[q];
    const double vn = v0 * n0 + v1 * n1 + v2 * n2;
    const double vt0 = v0 - vn * n0 - (wr1 * n2 - wr2 * n1);
    const double vt1 = v1 - vn * n1 - (wr2 * n0 - wr0 * n2);
    const double vt2 = v2 - vn * n2 - (wr0 * n1 - wr1 * n0);
    const double sqrt_rd = std::sqrt(r_eff * delta);
    const double k_t = kc.k_t * sqrt_rd;
    const double k_n = kc.k_n * sqrt_rd;
    const double gamma_n = kc.gamma_n * std::sqrt(sqrt_rd * m_eff);
    const double gamma_t = kc.gamma_t_n * gamma_n;
    const double f_n = k_n * delta - gamma_n * vn;
    double x0 = b.xix[q] + vt0 * dt, x1 = b.xiy[q] + vt1 * dt, x2 = b.xiz[q] + vt2 * dt;
    const double xn = x0 * n0 + x1 * n1 + x2 * n2;
    x0 -= xn * n0; x1 -= xn * n1; x2 -= xn * n2;
    double ft0 = -k_t * x0, ft1 = -k_t * x1, ft2 = -k_t * x2;
    const double ft_sq = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
    const double ft_max = kc.friction * std::fabs(f_n);
    const bool slip = ft_sq > ft_max * ft_max;
    // Both branches computed, one selected (ratio is used only when slipping, then ft_sq > 0).
    const double ratio = ft_max / std::sqrt(ft_sq);
    const double s0 = ft0 * ratio, s1 = ft1 * ratio, s2 = ft2 * ratio;
    const double d0 = ft0 - gamma_t * vt0, d1 = ft1 - gamma_t * vt1, d2 = ft2 - gamma_t * vt2;
    const double y0 = x0 * ratio, y1 = x1 * ratio, y2 = x2 * ratio;
    ft0 = slip ? s0 : d0;
    ft1 = slip ? s1 : d1;
    ft2 = slip ? s2 : d2;
    b.xix[q] = slip ? y0 : x0;
    b.xiy[q] = slip ? y1 : x1;
    b.xiz[q] = slip ? y2 : x2;
    b.fx[q] = f_n * n0 + ft0;
    b.fy[q] = f_n * n1 + ft1;
    b.fz[q] = f_n * n2 + ft2;
    b.cx[q] = n1 * ft2 - n2 * ft1;
    b.cy[q] = n2 * ft0 - n0 * ft2;
    b.cz[q] = n0 * ft1 - n1 * ft0;
    b.delta[q] = delta;
    b.vn[q] = vn;
    b.ovl[q] = delta / r_eff;
  }
