"""Exports of stored episodes: a Parquet bundle (re-importable) and the LeRobot v3.0 dataset layout."""

from server.export.lerobot import export_lerobot
from server.export.parquet import ExportFormatError, export_parquet, import_parquet, read_parquet_export

__all__ = ["ExportFormatError", "export_lerobot", "export_parquet", "import_parquet", "read_parquet_export"]
