"""Layer 9: result folders (CSV, JSON, netCDF), figures, animations and the HTML report.

The only layer that imports matplotlib. ``servoctc.output`` itself loads the I/O only.
"""

from .io import load_run, result_json, write_netcdf, write_run

__all__ = ["load_run", "result_json", "write_netcdf", "write_run"]
