/* agglo_criterion.h -- the fitted adhesive sticking criterion of agglo, in plain C (C99, no dependencies).
 *
 * The same arithmetic as criteria/kernel.py (numba); tests/test_criterion_c.py compiles this header with the
 * system compiler and checks it against the kernel on a table of cases, edges included. The OpenFOAM plugin
 * (coupling/openfoam_plugin/AggloCriterion.C) includes it. Everything is a static inline function: include it,
 * link nothing.
 *
 * Units SI. gamma is the surface energy of ONE surface (the work of adhesion is 2 gamma), as in agglo.
 *
 * For an impact of body 1 (radius r1, mass m1) on body 2 -- a sphere (radius r2), a flat wall, or a fibre
 * (a fixed cylinder of radius r2, impact in the plane normal to its axis) -- with relative normal and
 * tangential speeds vn (> 0: approaching) and vt >= 0:
 *
 *   R  = r1 r2/(r1 + r2) (sphere, fibre) or r1 (flat wall);  m* = m1 m2/(m1 + m2) (sphere) or m1 (wall, fibre)
 *   F_C = 3 pi gamma R,  a0 = (9 pi gamma R^2/E*)^(1/3),  delta_C = a0^2/(2 6^(1/3) R)   (seed's Eq. 2)
 *   V_CN0 = Phi sqrt(F_C delta_C/m*)             exact head-on JKR critical speed (criteria.analytic)
 *   V_orb = sqrt(F_C L/m*), L = r1 + r2          the orbital speed the bond holds (infinite for a flat wall)
 *   V_TM  = c0 (1 + c_mu mu) e_dry^c_e (V_CN0/V_orb)^c_a V_orb
 *   s = sqrt((vn/V_CN0)^2 + (vt/V_TM)^2)/(1 + b q),  q = (vt/V_TM)^2/((vn/V_CN0)^2 + (vt/V_TM)^2)
 *   stick <=> s < 1: vn_out = 0, vt_out = k_stick vt   (k_stick: see agglo_groups.kStick)
 *   rebound: e_n = e_dry sqrt(1 - 1/s),  e_t = 1 - min(k_r, k_mu mu (1 + e_n)(1 + k_a V_CN0/vn) vn/vt)
 *   no approach (vn <= 0): no contact, vn_out = -vn, vt_out = vt (the body leaves untouched)
 *
 * vn_out is the separating normal speed after the impact; the outgoing relative velocity is
 * vt_out t - vn_out n for an incoming vt t + vn n (n pointing from body 1 into body 2).
 */
#ifndef AGGLO_CRITERION_H
#define AGGLO_CRITERION_H

#include <math.h>

#ifdef __cplusplus
extern "C" {
#endif

/* the fitted coefficients, criteria/data/coefficients.json (field names as there) */
typedef struct {
    double c0, c_mu, c_e, c_a, b, k_r, k_mu, k_a;
} agglo_coef;

/* what depends only on the two materials (criteria.kernel.material_groups / criteria.formula.wall_groups) */
typedef struct {
    double Estar;   /* effective modulus E* (Pa) */
    double gamma;   /* effective surface energy of one surface (J/m^2) */
    double Phi;     /* V_CN0/V_s at alpha(e0): criteria/data/phi_table.json */
    double eDry;    /* realized dry restitution at alpha(e0) */
    double mu;      /* effective friction coefficient */
    double kStick;  /* outgoing tangential fraction of a stuck body: 5/7 (rolls on) on a wall or fibre with
                       mu > 0, 1 with mu = 0, 0 for a sphere pair (an agglomerate) */
    /* derived once by agglo_prepare_groups (F_C ~ R, delta_C ~ R^(1/3): the JKR scales at R = 1 m) */
    double kV0;     /* Phi^2 F_C delta_C / R^(4/3) */
    double kFC;     /* F_C / R */
    double kAd;     /* kV0/kFC: Ad^2 = (V_CN0/V_orb)^2 = kAd R^(1/3)/L */
    double kTM;     /* c0 (1 + c_mu mu) eDry^c_e */
} agglo_groups;

enum { AGGLO_REBOUND = 0, AGGLO_STICK = 1, AGGLO_NO_CONTACT = 2 };

/* JKR scales (seed's Eq. 2) */
static inline void agglo_jkr_scales(double R, double Estar, double gamma, double *FC, double *a0, double *dC)
{
    const double pi = 3.14159265358979323846;
    *FC = 3.0 * pi * gamma * R;
    /* pow(x, 1/3) as agglo.contact.params.jkr_scales computes it (x ** (1/3)), so that both agree to the
       last bit and decide alike at the boundary itself */
    *a0 = pow(9.0 * pi * gamma * R * R / Estar, 1.0 / 3.0);
    *dC = (*a0) * (*a0) / (2.0 * pow(6.0, 1.0 / 3.0) * R);
}

/* fill the derived fields kV0, kFC, kTM of g (once per material pair, not per impact) */
static inline void agglo_prepare_groups(agglo_groups *g, const agglo_coef *c)
{
    double FC, a0, dC;
    agglo_jkr_scales(1.0, g->Estar, g->gamma, &FC, &a0, &dC);
    g->kV0 = g->Phi * g->Phi * FC * dC;
    g->kFC = FC;
    g->kAd = (FC > 0.0) ? g->kV0 / FC : 0.0;
    g->kTM = c->c0 * (1.0 + c->c_mu * g->mu) * pow(g->eDry, c->c_e);
}

/* V_CN0 and V_TM of one impact geometry: contact radius R, effective mass meff, orbit radius L
   (L = INFINITY: flat wall, V_TM = INFINITY); g prepared by agglo_prepare_groups */
static inline void agglo_speeds(double R, double meff, double L, const agglo_groups *g, const agglo_coef *c,
                                double *v0, double *vtm)
{
    const double r3 = pow(R, 1.0 / 3.0);
    const double im = 1.0 / meff;
    *v0 = sqrt(g->kV0 * R * r3 * im);
    if (isinf(L) || g->kFC == 0.0) {
        *vtm = INFINITY;
    } else {
        const double vorb = sqrt(g->kFC * R * L * im);
        *vtm = g->kTM * pow(g->kAd * r3 / L, 0.5 * c->c_a) * vorb;
    }
}

/* s = sqrt((vn/V_CN0)^2 + (vt/V_TM)^2)/(1 + b q) for vn > 0; stick <=> s < 1. Outside 1e-150..1e150 the
   terms are scaled by the larger one: no square over- or underflows (vn = 1e-170 with vt = 1 or 0 is fine) */
static inline double agglo_severity(double vn, double vt, double v0, double vtm, const agglo_coef *c)
{
    if (!(v0 > 0.0)) {
        return INFINITY;
    }
    const double xn = vn / v0;
    const double xt = isinf(vtm) ? 0.0 : vt / vtm;
    const double M = fmax(xn, xt);
    if (M > 1e-150 && M < 1e150) {
        const double d = xn * xn + xt * xt;
        return sqrt(d) / (1.0 + c->b * (xt * xt / d));
    }
    if (M == 0.0) {
        return 0.0;
    }
    const double u = xn / M, w = xt / M;
    const double d = u * u + w * w;
    return M * sqrt(d) / (1.0 + c->b * (w * w / d));
}

/* the decision; returns AGGLO_STICK, AGGLO_REBOUND or AGGLO_NO_CONTACT */
static inline int agglo_decide(double vn, double vt, double v0, double vtm, const agglo_groups *g,
                               const agglo_coef *c, double *vn_out, double *vt_out)
{
    if (!(vn > 0.0)) {                         /* no approach: no contact, untouched */
        *vn_out = 0.0 - vn;                    /* (not -vn: vn = 0 leaves at 0, not -0) */
        *vt_out = vt;
        return AGGLO_NO_CONTACT;
    }
    const double s = agglo_severity(vn, vt, v0, vtm, c);
    const int stick = s < 1.0;
    /* both outcomes are computed and one is selected; e_n is only used for s >= 1 */
    const double en = g->eDry * sqrt(fmax(1.0 - 1.0 / s, 0.0));
    double et = 1.0;
    if (vt > 0.0) {
        /* (1 + k_a v0/vn) vn/vt written as (vn + k_a v0)/vt: no overflow for tiny vn */
        const double red = c->k_mu * g->mu * (1.0 + en) * (vn + c->k_a * v0) / vt;
        et = 1.0 - fmin(c->k_r, red);
    }
    *vn_out = stick ? 0.0 : en * vn;
    *vt_out = (stick ? g->kStick : et) * vt;
    return stick ? AGGLO_STICK : AGGLO_REBOUND;
}

#ifdef __cplusplus
}
#endif

#endif /* AGGLO_CRITERION_H */
