from . import lie as lie

__version__: str
__all__ = ["__version__", "lie"]
