"""The read-only dataset and prediction viewer (``cocotasks view``): a small Flask app, no database, no login.

``viewed_split`` reads a split once (task files, votes, predictions matched as the evaluator does, via
``cocotasks.task_view``); ``app`` serves one page and a JSON API over it; ``view_cli`` is the
command. The page draws with the annotation app's ``overlay.js``.
"""
