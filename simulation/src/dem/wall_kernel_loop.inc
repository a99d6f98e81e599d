// The loop of hertz_mindlin_wall_batch(), included once per instruction set (pair_kernel_*.cpp):
// hertz_mindlin() for grain-wall contacts (R* = R, m* = m, the wall at rest), the same operations
// in the same order, the slip test as a select. In scope: kc, dt, b, count.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC ivdep
#endif
  for (std::size_t q = 0; q < count; ++q) {
    const double n0 = b.nx[q], n1 = b.ny[q], n2 = b.nz[q];
    const double v0 = b.vx[q], v1 = b.vy[q], v2 = b.vz[q];
    const double wr0 = b.wrx[q], wr1 = b.wry[q], wr2 = b.wrz[q];
    const double delta = b.delta[q];
    const double vn = v0 * n0 + v1 * n1 + v2 * n2;
    const double vt0 = v0 - vn * n0 - (wr1 * n2 - wr2 * n1);
    const double vt1 = v1 - vn * n1 - (wr2 * n0 - wr0 * n2);
    const double vt2 = v2 - vn * n2 - (wr0 * n1 - wr1 * n0);
    const double sqrt_rd = std::sqrt(b.r[q] * delta);
    const double k_t = kc.k_t * sqrt_rd;
    const double k_n = kc.k_n * sqrt_rd;
    const double gamma_n = kc.gamma_n * std::sqrt(sqrt_rd * b.m[q]);
    const double gamma_t = kc.gamma_t_n * gamma_n;
    const double f_n = k_n * delta - gamma_n * vn;
    double x0 = b.xix[q] + vt0 * dt, x1 = b.xiy[q] + vt1 * dt, x2 = b.xiz[q] + vt2 * dt;
    const double xn = x0 * n0 + x1 * n1 + x2 * n2;
    x0 -= xn * n0; x1 -= xn * n1; x2 -= xn * n2;
    double ft0 = -k_t * x0, ft1 = -k_t * x1, ft2 = -k_t * x2;
    const double ft_sq = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
    const double ft_max = kc.friction * std::fabs(f_n);
    const bool slip = ft_sq > ft_max * ft_max;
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
    b.vn[q] = vn;
  }
