"""Training filters (torch): the trainable :class:`~.filter.Filter`, the sample-program language
(:mod:`.program`) and its losses (:mod:`.losses`, the threshold-slice losses of dither masks in
:mod:`.slices`, gridded patterns in :mod:`.grid`, task families in :mod:`.tasks`), and the
optimisation loop (:mod:`.train`).

Applying a trained filter needs none of this: :func:`e2e_apps.load_filter` reads a filter file as
plain numpy data and :mod:`e2e_apps.core` applies it with compiled kernels. Every module here
imports torch; each imports what it uses directly (nothing is registered by an import).
"""
