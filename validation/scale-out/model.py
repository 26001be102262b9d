"""The cost model of the fluid on N MPI ranks (docs/scale-out.md): estimates, from the
measured one-rank cost of a coupled iteration on this machine and assumed per-message costs of
two networks. Everything a rank sends or waits for per coupling iteration, term by term, as
fluid-node's slab code does it:

  transposes   4 spectral solves (3 Helmholtz, 1 Poisson) x 2 all-to-alls of the half-spectra,
               16 B x n x (nx/2+1) x nz each over the job; pairwise: N - 1 messages a rank each
  halos        6 fills (u, v, w after the step; p; w*; phi) x 2 send-receives of 2 rows of all
               y-planes each; 12 messages a rank, independent of N
  diagnostics  the first pass's all-gather, (7 + 3 ny + 1) values a z-plane, and two small ones
  markers      rank 0 scatters 7 values a marker (position, weight, force; those near a seam
               to two ranks) and 3 (the next markers), and gathers 3 velocities: 13 M values
               through rank 0's link, whatever N, and 3 x N messages; rank 0 packs them

    python3 model.py T1_SECONDS LATENCY_US BANDWIDTH_GBS > README-model.md

T1: the coupled iteration on one rank, this machine (fluid-mpi-check bench, 1 rank); the
local latency and bandwidth are printed for comparison only (shared memory, not a network).
"""
import sys

GRIDS = {
    "paper 80 x 128 x 80, 293 675 markers": ((80, 128, 80), 293_675),
    "4x: 160 x 128 x 160, 1 174 700 markers": ((160, 128, 160), 4 * 293_675),
}
NETWORKS = {
    "InfiniBand EDR (estimate: 1.5 us, 12 GB/s)": (1.5e-6, 12e9),
    "10 GbE TCP (estimate: 30 us, 1.1 GB/s)": (30e-6, 1.1e9),
}
RANKS = [8, 32, 128]


def limit(cells):
    nx, _, nz = cells
    return min(nz // 2, nx // 2 + 1)


def terms(cells, markers, n, alpha, beta):
    nx, ny, nz = cells
    nxh = nx // 2 + 1
    a2a_bytes = 16 * ny * nxh * nz  # one all-to-all over the job
    transposes = 8 * (a2a_bytes / n * (n - 1) / n / beta + (n - 1) * alpha)
    halo = 2 * nx * 8 * (3 * ny + 1) / 3  # two rows of one field's y-planes
    halos = 12 * (halo / beta + alpha)
    gathered = 8 * (7 + 3 * ny + 1) * nz
    diagnostics = gathered * (n - 1) / n / beta + 3 * (n - 1) * alpha
    # Two scatters and a gather, linear from rank 0: every byte through its link; and rank 0
    # packs and unpacks them (13 values a marker copied at about 5 GB/s: an estimate).
    markers_t = 8 * 13 * markers / beta + 3 * n * alpha + 8 * 13 * markers / 5e9
    return transposes, halos, diagnostics, markers_t


def main():
    t1, lat_us, bw = (float(a) for a in sys.argv[1:4])
    print(f"Inputs: the coupled iteration on one rank here T1 = {t1:.3f} s (paper grid); "
          f"this machine's shared-memory MPI: {lat_us:.1f} us, {bw:.2f} GB/s (measured, for "
          "comparison). The networks' figures are estimates, not measured.\n")
    for gname, (cells, m) in GRIDS.items():
        scale = (cells[0] * cells[1] * cells[2]) / (80 * 128 * 80)
        t = t1 * scale
        print(f"### {gname}\n")
        print(f"One rank: {t:.2f} s an iteration (T1 x {scale:.0f}, an estimate beyond the "
              f"paper grid). Slabs take at most {limit(cells)} ranks.\n")
        print("| network | ranks | compute | transposes | halos | diagnostics | markers via rank 0 | iteration | speed-up |")
        print("|---|---|---|---|---|---|---|---|---|")
        for net, (alpha, beta) in NETWORKS.items():
            for n in RANKS:
                if n > limit(cells):
                    print(f"| {net} | {n} | — | — | — | — | — | beyond the slabs' {limit(cells)}: pencils | — |")
                    continue
                tr, ha, di, mk = terms(cells, m, n, alpha, beta)
                comp = t / n
                total = comp + tr + ha + di + mk
                ms = lambda x: f"{1e3 * x:.1f} ms"
                print(f"| {net} | {n} | {ms(comp)} | {ms(tr)} | {ms(ha)} | {ms(di)} | {ms(mk)} | "
                      f"{ms(total)} | {t / total:.1f} |")
        print()
        # Where rank 0's marker traffic overtakes the computation it serves.
        for net, (alpha, beta) in NETWORKS.items():
            mk = terms(cells, m, 2, alpha, beta)[3]
            print(f"- {net}: the markers through rank 0 take {1e3 * mk:.1f} ms an iteration "
                  f"at any N; they pass the compute share T1/N beyond N ≈ {t / mk:.0f}.")
        print()


main()
