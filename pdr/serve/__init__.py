"""``pdr serve``: phones push their sensors live (Sensor Logger's HTTP push); the walk on a live page.

:mod:`pdr.serve.push` parses and checks a message, :mod:`pdr.serve.session` is one phone's session
(heading provider, steps, track), :mod:`pdr.serve.record` its recording, :mod:`pdr.serve.app` the
aiohttp application (needs the ``serve`` extra: ``pip install 'pdr[serve]'``). docs/serve.md has
the messages and the limits.
"""
