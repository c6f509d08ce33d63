"""Reading and writing the package's data: points files (numpy, text, CSV) and images (OpenImageIO)."""
