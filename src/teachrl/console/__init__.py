"""The web teaching console (``teachrl console``): watch the robot, click or speak, see it learn.

- :mod:`teachrl.console.worker`: the robot and its learning, in a thread of its own;
- :mod:`teachrl.console.hub`: fans the worker's messages and pictures out to every open tab;
- :mod:`teachrl.console.hearing`: push-to-talk and uploaded audio through the recognizer;
- :mod:`teachrl.console.app`: the FastAPI application (the page, the JSON API, the websocket).

Needs the ``web`` extra (FastAPI, uvicorn).
"""
