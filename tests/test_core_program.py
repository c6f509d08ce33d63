"""The sample-program parser: the seed's programs parse and evaluate; everything else is refused."""
import pytest
import torch
from hypothesis import given, settings, strategies as st

from e2e_apps.core.points import initial_points
from e2e_apps.training.program import KNOWN, Program, concentric_disk, parse
from e2e_apps.errors import ProgramError

X2 = torch.as_tensor(initial_points(256, 2, "random", seed=0, batch=2))
X3 = torch.as_tensor(initial_points(256, 3, "random", seed=0, batch=2))


@pytest.mark.parametrize("text, x", [
    ("bn(s)+proj(bn(s))", X3),
    ("bn(s) + bn(proj(s, 1)) + discrepancy(s)", X2),
    ("spectrum(grid(s,x))", X2),
    ("0.5*anisotropy(s) + bn(s, target='step', norm='l2')", X2),
    ("bn(prog(s)) - -1 * bn(proj(s, xz), fmax=20) / 2", X3),
    ("bn(radial(s), target='white')", X2),
])
def test_seed_programs_evaluate(text, x):
    loss = parse(text, target="step")(x)
    assert loss.ndim == 0 and torch.isfinite(loss)


def test_operator_around_loss_means_loss_of_operator():
    a = parse("proj(bn(s), 1)", target="white")(X2)
    b = parse("bn(proj(s, 1))", target="white")(X2)
    assert torch.allclose(a, b)


def test_grid_declares_fixed_axes():
    assert parse("bn(grid(s, xy))", target="white").fixed == (0, 1)


def test_weights_scale_losses():
    one = parse("bn(s)", target="white")(X2)
    assert torch.allclose(parse("3*bn(s) - bn(s)/2", target="white")(X2), 2.5 * one)


@pytest.mark.parametrize("text, needle", [
    ("bn(s", "syntax error"),
    ("foo(s)", "unknown function 'foo'"),
    ("bn(s).real", "Attribute"),
    ("__import__('os').system('ls')", "plain calls"),
    ("__import__('os')", "unknown function '__import__'"),
    ("bn(s, s)", "exactly one point set"),
    ("bn()", "exactly one point set"),
    ("bn(s) + 1", "cannot combine"),
    ("bn(s) * bn(s)", "cannot combine"),
    ("lambda: 1", "Lambda"),
    ("bn(q)", "unknown name 'q'"),
    ("proj(s, 7)", "proj() takes"),
    ("bn(s, tgt=1)", "keywords"),
    ("s", "must be a loss"),
    ("bn(s)[0]", "Subscript"),
    ("[bn(s)]", "List"),
    ("bn(s, norm='l3')", "norm"),
    ("prog(s, 2)", "fractions"),
    ("", "non-empty"),
])
def test_bad_programs_name_the_problem(text, needle):
    with pytest.raises(ProgramError) as info:
        parse(text)
    assert needle in str(info.value)


def test_errors_give_position_and_known_names():
    with pytest.raises(ProgramError) as info:
        parse("bn(s) + blu(s)")
    assert "col 9" in str(info.value) and "bn" in str(info.value)


def test_axis_beyond_pattern_is_refused():
    with pytest.raises(ProgramError, match="axis z"):
        parse("bn(proj(s, xz))", target="white")(X2)


names = st.sampled_from(KNOWN + ["x", "xy", "foo", "eval", "open", "os"])
atoms = st.one_of(names, st.integers(-3, 9).map(str), st.just("'bnot'"))
exprs = st.recursive(atoms, lambda inner: st.one_of(
    st.tuples(names, st.lists(inner, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})"),
    st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "."]), inner).map(" ".join)), max_leaves=8)


@settings(max_examples=300, deadline=None)
@given(text=st.one_of(exprs, st.text(max_size=30)))
def test_any_text_parses_or_raises_program_error(text):
    """Whatever the text, the parser either returns a Program or raises ProgramError — never
    another exception, and never runs anything."""
    try:
        program = parse(text, target="white")
    except ProgramError:
        return
    assert isinstance(program, Program)


def test_concentric_map_is_area_preserving():
    x = torch.as_tensor(initial_points(20000, 2, "random", seed=1)[None])
    d = concentric_disk(x)[0] - 0.5
    r2 = (d**2).sum(-1)
    assert torch.all(r2 <= 0.25 + 1e-9)
    assert abs((r2 < 0.125).double().mean().item() - 0.5) < 0.02  # half the area inside r = 1/(2√2)
