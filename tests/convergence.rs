//! Order of accuracy on a manufactured solution (METHOD.md §5, docs/deviations.md D6),
//! measured with the harness's study (`tflip_harness::study`, also used by `tflip audit`).
mod common;
use tflip::grid::Tensor;
use tflip::ops::Method;
use tflip_harness::study::observed_order;

fn order(method: Method, t: &Tensor, mehrstellen: bool) -> f64 {
    let (errs, order) = observed_order(method, t, mehrstellen);
    println!("{method:11} mehrstellen={mehrstellen:5} errors {errs:?} order {order:.3}");
    assert!(errs[0] > errs[1] && errs[1] > errs[2], "{method}: errors do not decrease: {errs:?}");
    order
}

/// For T = I: order 2 with the plain right-hand side, 4 with the compact (Mehrstellen) one.
fn second_order_plain_fourth_compact(method: Method) {
    let id = Tensor::IDENTITY;
    let plain = order(method, &id, false);
    assert!((plain - 2.0).abs() < 0.1, "{method} plain order {plain}");
    let compact = order(method, &id, true);
    assert!((compact - 4.0).abs() < 0.2, "{method} compact (Mehrstellen) order {compact}");
}

#[test]
fn nineteen_point_stencil_is_second_order_and_fourth_with_mehrstellen() {
    let id = Tensor::IDENTITY;
    second_order_plain_fourth_compact(Method::FaceEdge);
    let seven = order(Method::Isotropic, &id, false);
    assert!((seven - 2.0).abs() < 0.1, "7-point order {seven}");
}

/// The consistent methods stay second order for a rotated anisotropic tensor.
#[test]
fn consistent_methods_are_second_order_for_rotated_tensors() {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let t = common::eig([1.0, 0.3, 0.1], [r, r, 0.0], [0.0, 0.0, 1.0]);
    for method in [Method::FaceEdge, Method::FacesOnly] {
        let o = order(method, &t, false);
        assert!((o - 2.0).abs() < 0.15, "{method}: order {o}");
    }
}

/// The 27-point method (docs/deviations.md S19): for T = I second order with the plain
/// right-hand side and fourth with the compact one (`f + h²/12 Δ_h f`, as for the 19-point
/// stencil); for rotated tensors second order like face + edge. Printed: both methods'
/// errors, so whether the corners help on rotated linear tensors is read off the run.
#[test]
fn twenty_seven_point_method_orders() {
    second_order_plain_fourth_compact(Method::FaceEdgeCorner);
    let r = std::f64::consts::FRAC_1_SQRT_2;
    for t in [common::eig([1.0, 0.3, 0.1], [r, r, 0.0], [0.0, 0.0, 1.0]), common::eig([1.0, 0.01, 0.01], [r, r, 0.0], [0.0, 0.0, 1.0])] {
        let o27 = order(Method::FaceEdgeCorner, &t, false);
        let o19 = order(Method::FaceEdge, &t, false);
        assert!((o27 - 2.0).abs() < 0.15 && (o19 - 2.0).abs() < 0.15, "rotated: orders {o27} (27-point), {o19} (face + edge)");
    }
}
