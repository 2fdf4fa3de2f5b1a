"""Training one run: the ``Trainer`` loop (collect, update, test, log, checkpoint), checkpoints
and resume, signals, weight transfer, the memory preflight, and ``seeds=[...]`` as ordinary runs."""
