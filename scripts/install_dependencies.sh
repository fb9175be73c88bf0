#!/usr/bin/env bash
# Install the Debian 12 packages hopper needs, if any is missing.
# Why each is there: README.md, "What it is built on".
set -euo pipefail

packages=(
  # FEniCSx: DOLFINx C++ (pulls PETSc with MUMPS/SuperLU/SuiteSparse/hypre,
  # HDF5, OpenMPI), and FFCx/UFL/Basix to compile forms/*.py at build time
  libdolfinx-dev python3-ffcx python3-ufl python3-basix libbasix-dev
  # meshes: gmsh's C++ API (generation and .msh reading) and its CLI
  gmsh libgmsh-dev
  # fast BLAS for the sparse direct factorisations (Debian's default is slow)
  libopenblas0-serial
  # case files, command line, summary.json, terminal output
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libfmt-dev
  # build and tests
  cmake g++ make pkg-config openmpi-bin libgtest-dev libgmock-dev
  # pictures (wall-pressure profiles)
  python3-matplotlib python3-numpy
  # the independent F (bench/static_limit.py, a test): a cone program
  # (CVXOPT's interior point) with sparse KKT solves (SciPy's SuperLU)
  python3-cvxopt python3-scipy
  # the test that a real ParaView opens and renders a run's opening.xdmf
  # (tests/paraview): pvbatch and its Python modules (python3-paraview is
  # only a Recommends of paraview); Debian's ParaView renders through GLX
  # only, so xvfb-run (xvfb, xauth) gives it an X server. ~140 packages,
  # ~810 MB on disk, ~30 s to install; the test is skipped without pvbatch.
  paraview python3-paraview xvfb xauth
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_dependencies: all ${#packages[@]} Debian packages present"
  exit 0
fi
echo "install_dependencies: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
