"""OpenGL plumbing of the 3D view (:mod:`gui.views.scene_gl`): the 4.1 core context it needs, and
shader programs, vertex arrays and textures made from numpy arrays.

Qt's offscreen platform has no OpenGL context: :func:`opengl_available` is then False.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
from PyQt6.QtGui import QOffscreenSurface, QOpenGLContext, QSurfaceFormat
from PyQt6.QtOpenGL import (
    QOpenGLBuffer,
    QOpenGLShader,
    QOpenGLShaderProgram,
    QOpenGLTexture,
    QOpenGLVersionFunctionsFactory,
    QOpenGLVersionProfile,
    QOpenGLVertexArrayObject,
)

GL_VERSION = (4, 1)  # core profile: the newest macOS offers, and what PyQt6's function tables cover
SHADERS = Path(__file__).with_name("shaders")
# GL enums (PyQt6 exposes the functions, not the constants)
GL_FLOAT, GL_UNSIGNED_INT, GL_TRIANGLES, GL_LINES = 0x1406, 0x1405, 0x0004, 0x0001
GL_DEPTH_TEST, GL_DEPTH_BUFFER_BIT, GL_LEQUAL, GL_ALIASED_LINE_WIDTH_RANGE = 0x0B71, 0x0100, 0x0203, 0x846E


def surface_format() -> QSurfaceFormat:
    fmt = QSurfaceFormat()
    fmt.setVersion(*GL_VERSION)
    fmt.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    fmt.setDepthBufferSize(24)
    return fmt


def gl_functions(context: QOpenGLContext):
    """The GL 4.1 core function table of ``context`` (current), or None."""
    profile = QOpenGLVersionProfile()
    profile.setVersion(*GL_VERSION)
    profile.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    return QOpenGLVersionFunctionsFactory.get(profile, context)


@cache
def opengl_available() -> bool:
    """Whether this process can make the view's OpenGL context (tried once; needs a
    QGuiApplication). False on Qt's offscreen platform."""
    context, surface = QOpenGLContext(), QOffscreenSurface()
    context.setFormat(surface_format())
    surface.setFormat(surface_format())
    surface.create()
    if not (context.create() and context.makeCurrent(surface)):
        return False
    try:
        fmt = context.format()
        return (fmt.majorVersion(), fmt.minorVersion()) >= GL_VERSION and gl_functions(context) is not None
    finally:
        context.doneCurrent()


def program(vertex: str, fragment: str) -> QOpenGLShaderProgram:
    """The linked program of two files in :data:`SHADERS`; RuntimeError with the driver's log."""
    program = QOpenGLShaderProgram()
    for kind, name in ((QOpenGLShader.ShaderTypeBit.Vertex, vertex), (QOpenGLShader.ShaderTypeBit.Fragment, fragment)):
        if not program.addShaderFromSourceFile(kind, str(SHADERS / name)):
            raise RuntimeError(f"{name}: {program.log()}")
    if not program.link():
        raise RuntimeError(f"linking {vertex} + {fragment}: {program.log()}")
    return program


def vertex_array(program: QOpenGLShaderProgram, data: np.ndarray, layout, indices: np.ndarray | None = None):
    """A vertex array over ``data`` (n, k) float32 with attributes ``layout`` = ((location,
    first column, width), …), and an element buffer of ``indices`` (m,) uint32 when given."""
    data = np.ascontiguousarray(data, np.float32)
    vao = QOpenGLVertexArrayObject()
    vao.create()
    vao.bind()
    buffers = [QOpenGLBuffer(QOpenGLBuffer.Type.VertexBuffer)]
    buffers[0].create()
    buffers[0].bind()
    buffers[0].allocate(data, data.nbytes)
    for location, first, width in layout:
        program.enableAttributeArray(location)
        program.setAttributeBuffer(location, GL_FLOAT, 4 * first, width, 4 * data.shape[1])
    if indices is not None:
        buffers.append(QOpenGLBuffer(QOpenGLBuffer.Type.IndexBuffer))
        buffers[1].create()
        buffers[1].bind()
        indices = np.ascontiguousarray(indices, np.uint32)
        buffers[1].allocate(indices, indices.nbytes)
    vao.release()
    return vao, buffers


def texture(image: np.ndarray) -> QOpenGLTexture:
    """An (h, w, 4) uint8 RGBA or (h, w) float32 image as a texture for texelFetch."""
    tex = QOpenGLTexture(QOpenGLTexture.Target.Target2D)
    rgba = image.ndim == 3
    tex.setFormat(QOpenGLTexture.TextureFormat.RGBA8_UNorm if rgba else QOpenGLTexture.TextureFormat.R32F)
    tex.setSize(image.shape[1], image.shape[0])
    tex.setMipLevels(1)
    tex.setMinMagFilters(QOpenGLTexture.Filter.Nearest, QOpenGLTexture.Filter.Nearest)
    tex.setWrapMode(QOpenGLTexture.WrapMode.ClampToEdge)
    tex.allocateStorage()
    tex.setData(
        QOpenGLTexture.PixelFormat.RGBA if rgba else QOpenGLTexture.PixelFormat.Red,
        QOpenGLTexture.PixelType.UInt8 if rgba else QOpenGLTexture.PixelType.Float32,
        np.ascontiguousarray(image),
    )
    return tex


def destroy(vertex_array) -> None:
    """Free a (vertex array, buffers) pair of :func:`vertex_array`."""
    vao, buffers = vertex_array
    for buffer in buffers:
        buffer.destroy()
    vao.destroy()
