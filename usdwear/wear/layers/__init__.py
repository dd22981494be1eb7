"""The wear layers, one module per imperfection (thesis 2.1, 3.2, 4.1).

Every layer answers the same three questions, each a function of its module:

- ``patterns(block, ...)``: its story-independent maps on one row block of the baked maps
  (:class:`usdwear.wear.layers.base.PatternBlock`), kept between stories in the
  :class:`usdwear.wear.patterns.PatternCache` as one ``LayerMaps`` dataclass of (N, N) maps;
- ``masks(used, patterns, look, ...)``: where it is in one story, from the slope-blurred usage
  of a row block (a small frozen dataclass of (R, N) masks);
- ``layer(surface, story)``: how it changes the :class:`usdwear.wear.layers.base.Surface`
  below it, in place, on one row block.

Its numbers are fields of the look (:mod:`usdwear.look`; each module doc says which). The
modules, bottom to top: :mod:`.under` (cement, wood or the asset's own material), :mod:`.paint`
(the coat), :mod:`.edge` (where the coat wears through), :mod:`.walk` (walked surfaces, stairs,
polish), :mod:`.scratches`, :mod:`.dirt` (stain, film, deposit), :mod:`.dust`; :mod:`.bound`
carries the asset's own materials. :mod:`usdwear.wear.stack` runs them: the order of the
masks, and the layering order as one list (``LAYER_ORDER``).
"""
