"""A lean OpenGL draw path for the env's frames: baked vertex colours x texture, no lights,
straight into a single-sample framebuffer, in the context pyrender made.

Why not pyrender's own loop: for our scenes (a dozen merged chunks, lighting baked into the
vertex colours) a pyrender frame spends most of its time outside the rasteriser -- about 85
uniform uploads a frame, each looking its location up again, a per-vertex matrix inverse in
its vertex shader, two framebuffer blits and a depth read-back that the RGB sensor never
uses. This module draws the same triangles with the same arithmetic as pyrender's flat shader
(``P * V * position``; albedo = texture x vertex colour, clamped; the same texture upload,
mipmaps and sampler), in the same order, so a frame is equal pixel for pixel to pyrender's
(``tests/test_render_fast.py``), and reads depth back only when asked.

Frames: world z up, camera pose in OpenGL convention (see :func:`render.camera_pose_matrix`);
depth is z-depth along the optical axis in metres, 0 where nothing was hit.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

VERTEX_SHADER = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec4 color_0;
#ifdef TEXTURED
layout(location = 2) in vec2 texcoord_0;
out vec2 uv_0;
#endif
layout(location = 3) in mat4 inst_m;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
out vec4 color_multiplier;
void main()
{
    gl_Position = P * V * M * inst_m * vec4(position, 1);
    color_multiplier = color_0;
#ifdef TEXTURED
    uv_0 = texcoord_0;
#endif
}
"""

FRAGMENT_SHADER = """#version 330 core
in vec4 color_multiplier;
#ifdef TEXTURED
in vec2 uv_0;
uniform sampler2D base_color_texture;
#endif
out vec4 frag_color;
void main()
{
    vec4 base_color = vec4(1.0);
#ifdef TEXTURED
    base_color = base_color * texture(base_color_texture, uv_0);
#endif
    base_color *= color_multiplier;
    frag_color = clamp(base_color, 0.0, 1.0);
}
"""


EYE = np.eye(4, dtype=np.float32)


@dataclass
class Chunk:
    """One uploaded mesh: its vertex array, index count and texture (0: none)."""

    vao: int
    buffers: tuple[int, ...]
    count: int
    texture: int


def _compile(defines: str) -> int:
    from OpenGL import GL
    from OpenGL.GL import shaders

    def src(text: str) -> str:
        head, body = text.split("\n", 1)
        return f"{head}\n{defines}{body}"

    return shaders.compileProgram(
        shaders.compileShader(src(VERTEX_SHADER), GL.GL_VERTEX_SHADER),
        shaders.compileShader(src(FRAGMENT_SHADER), GL.GL_FRAGMENT_SHADER), validate=False)


class FlatPrograms:
    """The two shader programs (untextured, textured) and their uniform locations, made
    once per GL context."""

    def __init__(self) -> None:
        from OpenGL import GL

        self.programs = {False: _compile(""), True: _compile("#define TEXTURED\n")}
        self.locations = {t: {n: GL.glGetUniformLocation(p, n)
                              for n in ("M", "V", "P", "base_color_texture")}
                          for t, p in self.programs.items()}

    def delete(self) -> None:
        from OpenGL import GL

        for p in self.programs.values():
            GL.glDeleteProgram(p)
        self.programs = {}


def upload_texture(image: np.ndarray) -> int:
    """(H, W, 3) uint8 image -> a GL texture, as pyrender uploads a ``Texture`` (rows
    flipped, RGB, mipmapped, linear / trilinear filtering, repeat)."""
    from OpenGL import GL

    h, w = image.shape[:2]
    data = np.ascontiguousarray(np.flip(image, axis=0).reshape(-1))
    tex = GL.glGenTextures(1)
    GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
    GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGB, w, h, 0, GL.GL_RGB, GL.GL_UNSIGNED_BYTE,
                    data)
    GL.glGenerateMipmap(GL.GL_TEXTURE_2D)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_LINEAR)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_LINEAR)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_S, GL.GL_REPEAT)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_T, GL.GL_REPEAT)
    GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
    return int(tex)


def upload_chunk(positions: np.ndarray, colors: np.ndarray, faces: np.ndarray,
                 uv: np.ndarray | None, texture: int) -> Chunk:
    """Positions (N, 3) m, colours (N, 4) in [0, 1], faces (F, 3), uv (N, 2) or None ->
    a :class:`Chunk` (float32 vertices, uint32 indices)."""
    from OpenGL import GL

    cols = [np.asarray(positions, np.float32), np.asarray(colors, np.float32)]
    if uv is not None:
        cols.append(np.asarray(uv, np.float32))
    data = np.ascontiguousarray(np.hstack(cols), np.float32)
    index = np.ascontiguousarray(faces, np.uint32).reshape(-1)
    vao = GL.glGenVertexArrays(1)
    GL.glBindVertexArray(vao)
    vbo, ebo = GL.glGenBuffers(2)
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, vbo)
    GL.glBufferData(GL.GL_ARRAY_BUFFER, data.nbytes, data, GL.GL_STATIC_DRAW)
    stride, offset = data.shape[1] * 4, 0
    for loc, size in enumerate((3, 4, 2)[:len(cols)]):
        GL.glVertexAttribPointer(loc, size, GL.GL_FLOAT, GL.GL_FALSE, stride,
                                 ctypes.c_void_p(offset))
        GL.glEnableVertexAttribArray(loc)
        offset += 4 * size
    inst = GL.glGenBuffers(1)  # one identity instance matrix, as pyrender feeds its shader
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, inst)
    eye = np.eye(4, dtype=np.float32).reshape(-1)
    GL.glBufferData(GL.GL_ARRAY_BUFFER, eye.nbytes, eye, GL.GL_STATIC_DRAW)
    for col in range(4):
        GL.glVertexAttribPointer(3 + col, 4, GL.GL_FLOAT, GL.GL_FALSE, 64,
                                 ctypes.c_void_p(16 * col))
        GL.glEnableVertexAttribArray(3 + col)
        GL.glVertexAttribDivisor(3 + col, 1)
    GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, ebo)
    GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, index.nbytes, index, GL.GL_STATIC_DRAW)
    GL.glBindVertexArray(0)
    return Chunk(int(vao), (int(vbo), int(ebo), int(inst)), int(index.size), int(texture))


def delete_chunks(chunks: list[Chunk], textures: list[int]) -> None:
    """Free the chunks' vertex arrays and buffers and the given textures."""
    from OpenGL import GL

    for c in chunks:
        GL.glDeleteVertexArrays(1, [c.vao])
        GL.glDeleteBuffers(len(c.buffers), list(c.buffers))
    if textures:
        GL.glDeleteTextures(textures)


class Target:
    """A single-sample RGBA8 + 24-bit depth framebuffer of (width, height) pixels."""

    def __init__(self, width: int, height: int) -> None:
        from OpenGL import GL

        self.size = (int(width), int(height))
        self.color, self.depth = GL.glGenRenderbuffers(2)
        for rb, fmt in ((self.color, GL.GL_RGBA), (self.depth, GL.GL_DEPTH_COMPONENT24)):
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rb)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, width, height)
        self.fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self.fbo)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                     GL.GL_RENDERBUFFER, self.color)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT,
                                     GL.GL_RENDERBUFFER, self.depth)
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"offscreen framebuffer incomplete (status {status:#x})")

    def delete(self) -> None:
        from OpenGL import GL

        GL.glDeleteFramebuffers(1, [self.fbo])
        GL.glDeleteRenderbuffers(2, [self.color, self.depth])


def linear_depth(ndc_depth: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """Window depth in [0, 1] (H, W) float32 -> z-depth in metres, 0 where 1 (nothing hit);
    the same arithmetic as pyrender's read-back."""
    far = ndc_depth == 1.0
    d = 2.0 * ndc_depth - 1.0
    hit = ~far
    d[hit] = (2.0 * znear * zfar) / (zfar + znear - d[hit] * (zfar - znear))
    d[far] = 0.0
    return d


def draw(programs: FlatPrograms, target: Target,
         draws: list[tuple[Chunk, list[tuple[int, int]]]], V: np.ndarray, P: np.ndarray,
         znear: float, zfar: float, with_depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Draw each chunk's face ranges [first, end), chunks in the given order, with view V
    and projection P (4, 4) -> RGB (H, W, 3) uint8 and, if ``with_depth``, depth (H, W)
    float32 metres (else None)."""
    from OpenGL import GL

    w, h = target.size
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, target.fbo)
    GL.glViewport(0, 0, w, h)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthMask(GL.GL_TRUE)
    GL.glDepthFunc(GL.GL_LESS)
    GL.glDepthRange(0.0, 1.0)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glDisable(GL.GL_BLEND)
    GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
    GL.glClearColor(0.0, 0.0, 0.0, 1.0)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    v32, p32 = np.asarray(V, np.float32), np.asarray(P, np.float32)
    for textured in {c.texture != 0 for c, _ in draws}:  # each program keeps its uniforms
        loc = programs.locations[textured]
        GL.glUseProgram(programs.programs[textured])
        GL.glUniformMatrix4fv(loc["M"], 1, GL.GL_TRUE, EYE)
        GL.glUniformMatrix4fv(loc["V"], 1, GL.GL_TRUE, v32)
        GL.glUniformMatrix4fv(loc["P"], 1, GL.GL_TRUE, p32)
        if textured:
            GL.glUniform1i(loc["base_color_texture"], 0)
    current = None
    GL.glActiveTexture(GL.GL_TEXTURE0)
    for c, ranges in draws:
        textured = c.texture != 0
        if textured is not current:
            current = textured
            GL.glUseProgram(programs.programs[textured])
        if textured:
            GL.glBindTexture(GL.GL_TEXTURE_2D, c.texture)
        GL.glBindVertexArray(c.vao)
        if len(ranges) == 1:
            a, b = ranges[0]
            GL.glDrawElements(GL.GL_TRIANGLES, 3 * (b - a), GL.GL_UNSIGNED_INT,
                              ctypes.c_void_p(12 * a))
        else:
            counts = np.array([3 * (b - a) for a, b in ranges], np.int32)
            offsets = (ctypes.c_void_p * len(ranges))(*[12 * a for a, _ in ranges])
            GL.glMultiDrawElements(GL.GL_TRIANGLES, counts, GL.GL_UNSIGNED_INT, offsets,
                                   len(ranges))
    GL.glBindVertexArray(0)
    GL.glUseProgram(0)
    GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
    rgb = np.frombuffer(GL.glReadPixels(0, 0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE),
                        np.uint8).reshape(h, w, 3)[::-1]
    depth = None
    if with_depth:
        raw = np.frombuffer(GL.glReadPixels(0, 0, w, h, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT),
                            np.float32).reshape(h, w)[::-1].copy()
        depth = linear_depth(raw, znear, zfar)
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
    return np.ascontiguousarray(rgb), depth
