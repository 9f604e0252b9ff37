"""Type stubs of the compiled module (the public API is in shapeprint/__init__.py)."""

from typing import Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

def _laplacian(
    points: F64, faces: Optional[I64], params_json: str
) -> Tuple[int, I64, I64, F64, F64, F64, F64]: ...
def _eigsh(
    n: int, indptr: I64, indices: I64, data: F64, mass: F64, k: int, options_json: str
) -> Tuple[F64, F64, str]: ...
def _spectrum(
    points: F64, faces: Optional[I64], params_json: str, k: int, options_json: str
) -> Tuple[F64, F64, str, F64, F64]: ...
def _descriptor(
    evals: F64, evecs: F64, mass: F64, curvature: Optional[F64], params_json: str
) -> F64: ...
def _fit_gmm(
    x: F64, weights: Optional[F64], params_json: str, seed: int
) -> Tuple[F64, F64, F64, str]: ...
def _encode(
    x: F64, weights: F64, means: F64, variances: F64, point_weights: Optional[F64], params_json: str
) -> F64: ...
def _dissimilarities(x: F64, params_json: str) -> F64: ...
def _score(d: F64, row_class: list[int], class_names: list[str], row_model: list[int]) -> str: ...
def _read_shape(path: str) -> Tuple[F64, Optional[I64]]: ...
def _read_cla(path: str) -> str: ...
def _run(
    path: str, data_root: Optional[str], cache: str, out: str, jobs: Optional[int]
) -> str: ...
