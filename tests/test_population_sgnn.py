"""The population SGNN (members stacked on a leading axis) equals each member's solo SGNN."""

import pytest
import torch

from svmix.algos.population import nets
from svmix.nn.sgnn import SGNN


@pytest.mark.parametrize("shift,monotone,normalise", [("adjacency", False, False),
                                                      ("adjacency", True, True),
                                                      ("laplacian", False, True)])
def test_population_sgnn_matches_solo_members(shift, monotone, normalise):
    torch.manual_seed(0)
    n, rows, keep = 6, 17, (0.5, 0.8)
    solos = [SGNN(n, num_filters=4, order=3, keep_prob=p, shift=shift, normalise=normalise,
                  monotone=monotone, readout_hidden=8) for p in keep]
    params = {f"sgnn.{name}": torch.stack([dict(s.named_parameters())[name].detach() for s in solos])
              .requires_grad_(True)
              for name, _ in solos[0].named_parameters()}
    values = torch.randn(len(solos), rows, n)
    mask = torch.rand(len(solos), rows, n) > 0.25
    seeds = (3, 4)
    noise = nets.draw_res_noise([torch.Generator().manual_seed(s) for s in seeds],
                                [rows, rows], 3, n, 4)
    pop = nets._sgnn(params, solos[0], values, mask, noise, torch.tensor(keep))
    pop.square().sum().backward()
    for k, solo in enumerate(solos):
        out = solo(values[k], mask[k], generator=torch.Generator().manual_seed(seeds[k]))
        out.square().sum().backward()
        assert out.abs().max() > 0
        torch.testing.assert_close(pop[k], out, rtol=1e-5, atol=1e-6)
        for name, prm in solo.named_parameters():
            torch.testing.assert_close(params[f"sgnn.{name}"].grad[k], prm.grad,
                                       rtol=1e-5, atol=1e-6)


def test_res_noise_is_each_members_own_draw_and_pads_with_ones():
    # Member k's block is what torch.rand of its shape draws from its generator (the solo
    # SGNN's draw); rows past its count are 1.0, which no keep probability keeps.
    order, n, f, rows = 3, 5, 4, [7, 3]
    noise = nets.draw_res_noise([torch.Generator().manual_seed(s) for s in (11, 12)], rows,
                                order, n, f)
    pairs = n * (n - 1) // 2
    assert noise.shape == (order, pairs, 2, 7, f)
    for k, (seed, r) in enumerate(zip((11, 12), rows)):
        solo = torch.rand((order, pairs, r, f), generator=torch.Generator().manual_seed(seed))
        assert torch.equal(noise[:, :, k, :r], solo)
        assert bool((noise[:, :, k, r:] == 1.0).all())
    assert noise[:, :, 1, 3:].numel() > 0
