"""OpenGL plumbing shared by every pass: context creation and the raw-GL stencil helper.

Only :mod:`runtime.gl.stencil` calls PyOpenGL; everything else goes through moderngl.
"""
