#!/usr/bin/env python3
"""Linear stability of dashpot schemes on one mode of a bed (docs/contact-model.md).

Run: /usr/bin/python3 scripts/dashpot_stability.py (numpy; a few seconds).

The model. A particle with N identical sticking contacts, its neighbours moving as lam times it
(lam in [-1, 1]): its own contacts give the mode a stiffness K_s and damping C_s, the neighbours'
motion adds lam times that, so y'' = -(1 + lam) K_s y - (1 + lam) C_s y'. lam = 1 is the worst
case: every contact's slip (or normal approach) doubled. Two families:
  spin of a sphere (radius r, I = 2/5 m r^2) with N contacts: K_s = N k_t r^2 / I,
      C_s = N gamma_t r^2 / I (lam = 1: neighbours spinning the same way, as meshing gears do not);
  a normal mode, N contacts spread over 3 axes: K_s = (N/3) k_n / m, C_s = (N/3) gamma_n / m.
The paper's contact: e = 0.1, t_c = 0.05 at m_eff = 1/2 (m = 1), k_t = 2/7 k_n, gamma_t = 2/7 gamma_n.

Velocity Verlet: v+ = v + h/2 a, y += h v+, forces at t_{n+1}, v' = v+ + h/2 a'. The schemes
differ in the velocity the dashpots see at t_{n+1}:
  half      v+ (what LAMMPS and MercuryDPM do);
  ab2       Adams-Bashforth v_n + h (3/2 a_n - 1/2 a_{n-1}) (tumbler's tangential dashpot until
            2026-12-13);
  pair      each contact's own implicit prediction: its own force at t_{n+1} (elastic known,
            dashpot implicit), every other force at t_n (tumbler's normal dashpot until then). A
            contact holds 2/((1 + lam) N) of the mode;
  particle  each particle's own damping implicit, the neighbours' velocities at their guess
            g = v_n + h a_n (a per-particle implicit damping, one Jacobi sweep);
  newton    (tumbler since 2026-12-13) forces at the guess g, then one Newton step with the
            particle's own damping matrix doubled for contacts between free bodies:
            v' = g + (u - g) / (1 + h/2 * 2 C_s), u = v+ + h/2 a(g);
  implicit  the dashpots at the exact v' (trapezoidal in the damping);
  pairwise  (not used; printed last) newton, then the pair forces re-evaluated, linearly, at the
            Newton iterate: pairwise equal and opposite, so momentum is kept, at one more pass.
The amplification matrix of one step is built column by column; a scheme is stable where its
spectral radius is <= 1 for every lam.
"""
import numpy as np

TC, E = 0.05, 0.1
KN = 0.5 * (np.pi**2 + np.log(E)**2) / TC**2
GN = -np.log(E) / TC
KT, GT = 2 / 7 * KN, 2 / 7 * GN
R, M = 0.5, 1.0
I = 0.4 * M * R * R
LAMS = np.linspace(-1, 1, 41)
SCHEMES = ['half', 'ab2', 'pair', 'particle', 'newton', 'implicit']


def step(scheme, st, h, Ks, Cs, lam, N, kappa=2.0):
    y, v, a, a_prev, own_prev = st
    K, C = (1 + lam) * Ks, (1 + lam) * Cs
    vh = v + 0.5 * h * a
    y1 = y + h * vh
    g = vh + 0.5 * h * a  # v_n + h a_n
    if scheme == 'half':
        a1 = -K * y1 - C * vh
    elif scheme == 'ab2':
        a1 = -K * y1 - C * (v + h * (1.5 * a - 0.5 * a_prev))
    elif scheme == 'pair':
        share = 2.0 / ((1 + lam) * N) if lam > -1 else 0.0
        Ko, Co = share * K, share * C
        u = (vh + 0.5 * h * (a - Ko * y1 - own_prev)) / (1 + 0.5 * h * Co)
        a1 = -K * y1 - C * u
        own_prev = -Ko * y1 - Co * u
    elif scheme == 'particle':
        v1 = (vh + 0.5 * h * (-K * y1 - lam * Cs * g)) / (1 + 0.5 * h * Cs)
        a1 = 2 * (v1 - vh) / h
    elif scheme == 'newton':
        u = vh + 0.5 * h * (-K * y1 - C * g)
        v1 = g + (u - g) / (1 + 0.5 * h * kappa * Cs)
        a1 = 2 * (v1 - vh) / h
    elif scheme == 'pairwise':  # newton, then every pair's dashpot re-evaluated at the iterate
        u = vh + 0.5 * h * (-K * y1 - C * g)
        x = g + (u - g) / (1 + 0.5 * h * kappa * Cs)
        a1 = -K * y1 - C * x
    elif scheme == 'implicit':
        v1 = (vh - 0.5 * h * K * y1) / (1 + 0.5 * h * C)
        a1 = 2 * (v1 - vh) / h
    if scheme != 'pair':
        own_prev = 0.0  # not a state of this scheme
    return np.array([y1, vh + 0.5 * h * a1, a1, a, own_prev])


def radius(scheme, h, Ks, Cs, N, **kw):
    worst = 0.0
    for lam in LAMS:
        A = np.zeros((5, 5))
        for k in range(5):
            e = np.zeros(5)
            e[k] = 1.0
            A[:, k] = step(scheme, e, h, Ks, Cs, lam, N, **kw)
        worst = max(worst, max(abs(np.linalg.eigvals(A))))
    return worst


def largest_stable_dt(scheme, Ks, Cs, N, **kw):
    """The first dt / t_c (scanned in steps of t_c/400) at which the scheme is unstable."""
    for h in np.arange(1, 401) * TC / 400:
        if radius(scheme, h, Ks, Cs, N, **kw) > 1 + 1e-9:
            return h / TC
    return float('inf')


def spin(N):
    return N * KT * R * R / I, N * GT * R * R / I


def normal(N):
    return (N / 3) * KN / M, (N / 3) * GN / M


if __name__ == '__main__':
    print(f"paper contact: k_n = {KN:.1f}, gamma_n = {GN:.2f}, k_t = {KT:.1f}, gamma_t = {GT:.2f}")
    for name, mode in (('spin of a sphere', spin), ('normal mode', normal)):
        print(f"\n{name}, N contacts: largest stable dt / t_c (worst over lam)")
        print("N    C dt at t_c/50  " + " ".join(f"{s:>9}" for s in SCHEMES))
        for N in (1, 2, 4, 6, 8, 12):
            Ks, Cs = mode(N)
            row = " ".join(f"{largest_stable_dt(s, Ks, Cs, N):9.3f}" for s in SCHEMES)
            print(f"{N:<4} {2 * Cs * TC / 50:14.2f}  {row}")
    Ks, Cs = spin(6)
    print("\nspin of a sphere with 6 contacts: spectral radius of one step (worst over lam)")
    print("dt       C dt " + " ".join(f"{s:>9}" for s in SCHEMES))
    for div in (50, 40, 33, 25, 20, 10, 5):
        h = TC / div
        print(f"t_c/{div:<3} {2 * Cs * h:5.2f} " + " ".join(f"{radius(s, h, Ks, Cs, 6):9.4f}" for s in SCHEMES))
    print("\nnewton with the damping matrix scaled by kappa (2: the majorant used): largest stable dt / t_c")
    print("mode          " + " ".join(f"k={k:<6}" for k in (1, 2, 3, 4, 8)))
    for name, (Ks, Cs), N in (('spin N=6', spin(6), 6), ('spin N=12', spin(12), 12), ('normal N=12', normal(12), 12)):
        print(f"{name:<13} " + " ".join(f"{largest_stable_dt('newton', Ks, Cs, N, kappa=k):8.3f}" for k in (1, 2, 3, 4, 8)))
    print("\npairwise (newton, then the pair forces at the iterate; keeps momentum): largest stable dt / t_c")
    for name, mode in (('spin', spin), ('normal', normal)):
        print(f"{name:<7}" + " ".join(f"N={N}: {largest_stable_dt('pairwise', *mode(N), N):.3f}" for N in (1, 4, 6, 12)))
