"""A Cycles render of baked objects through a preview material: `render-preview` and the
compression benchmark's float-against-decoded renders set it up here."""

from ..scene.cycles_settings import configure_cycles


def prepare_preview_render(scene, objects, material, width, samples, seed=None, max_bounces=None):
    """Give each of ``objects`` only ``material``, and make ``scene`` render ``width`` pixels wide
    (the height from the scene's aspect, at 100 %) with Cycles at exactly ``samples`` samples.

    The samples are fixed (no adaptive sampling, no denoising, configure_cycles), so two
    renders that are compared pixel by pixel take the same samples. ``seed`` and
    ``max_bounces`` as in configure_cycles. Returns the scene.
    """
    for obj in objects:
        obj.data.materials.clear()
        obj.data.materials.append(material)
    render = scene.render
    aspect = render.resolution_y / render.resolution_x
    render.resolution_x, render.resolution_y = width, max(1, round(width * aspect))
    render.resolution_percentage = 100
    return configure_cycles(scene, samples, seed=seed, max_bounces=max_bounces)
