"""Reading and writing the package's data: images (:mod:`.images`, OpenImageIO; :mod:`.png`, Pillow),
colour decoding (:mod:`.colour` transfer curves, :mod:`.icc` profiles), points files (:mod:`.points`),
dot drawings (:mod:`.vector`, SVG/PDF), and the output rule every writer follows (:mod:`.outputs`)."""
