"""``modman demo``: the simulated ModMan running the paper's story, streamed to the browser viewer.

:class:`~modman.demo.story.Story` is the story on the simulated bus and its master;
:class:`~modman.demo.system.Demo` runs it with the stream server and the viewer process.
"""

from modman.demo.story import Pace, Step, Story

__all__ = ["Pace", "Step", "Story"]
