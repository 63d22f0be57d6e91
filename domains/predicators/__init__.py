"""The Predicators families (cover, blocks, painting, pybullet_cover), re-implemented from
upstream's specification (Learning-and-Intelligent-Systems/predicators at 5bd3f5bd) and
checked value for value against golden fixtures. Shared machinery: :mod:`.common`."""
