"""A snippet that makes importing the training stack fail, for subprocess tests of
the NumPy-only modules."""

BLOCK = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {'jax', 'jaxlib', 'flax', 'optax', 'chex', 'orbax', 'brax'}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
"""
