# conda route: conda env create -f environment.yml && conda activate grains_lite
# The same packages as pyproject.toml (CPU torch from the pytorch channel).
name: grains_lite
channels:
  - pytorch
  - conda-forge
dependencies:
  - python=3.11
  - pytorch=2.13.0
  - cpuonly
  - numpy>=1.26
  - scipy>=1.11
  - matplotlib>=3.8
  - pyvista>=0.44
  - trame
  - trame-vtk
  - trame-vuetify
  - nest-asyncio
  - trimesh>=4.0
  - ipywidgets>=8.1
  - jupyterlab>=4.0
  - ipykernel>=6.29,<7
  - tqdm>=4.66
  - pyyaml>=6
  - psutil>=5.9
  - pytest>=8
  - hypothesis>=6.100
  - ruff>=0.6
  - pip
  - pip:
      - otter-grader>=7,<8
      - nbmake>=1.5
      - playwright>=1.45
      - import-linter>=2.1
      - -e .
