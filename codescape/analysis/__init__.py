"""Landscape analysis: regions, gradient covariance, spectra, dimensionality, coupling, slices."""

from .chaos import ftle
from .figures import plot_all, plot_coupling, plot_dimensionality, plot_eigenspectrum, plot_slices
from .regions import RegionSet, default_samples, sample_region, sample_regions, slice_2d
from .structure import contributions, effective_dimensionality, explained_variance, gradient_covariance, spectrum

__all__ = [
    "gradient_covariance", "spectrum", "explained_variance", "effective_dimensionality", "contributions",
    "sample_regions", "sample_region", "slice_2d", "RegionSet", "default_samples", "ftle",
    "plot_all", "plot_eigenspectrum", "plot_dimensionality", "plot_coupling", "plot_slices",
]
