//! The projection methods and the readings of the thesis they can be run under.
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// Which discretization of the T-Poisson problem to use. One spelling everywhere — scene
/// files, the command line, JSON reports: [`Method::name`], parsed by `FromStr` (serde goes
/// through the same two).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Chapter 4: 6 faces + 12 edges (18-point divergence, 19-point stencil for T = I).
    FaceEdge,
    /// Beyond the thesis (§6's future work): chapter 4 plus the 8 cell corners, divergence
    /// weights 23/45 (faces), 14/45 (edges), 8/45 (corners) so that T = I gives the compact
    /// 27-point Laplacian of Gupta and Kouatchou (1998), (−128, 14, 3, 1) / 30h²
    /// (docs/deviations.md S19).
    FaceEdgeCorner,
    /// Chapter-4 T-gradient on the 6 faces only (§5.2.2 variant b); 7-point for T = I.
    FacesOnly,
    /// Chapter 3: the face-based pulse mask mapped by Φ (Parreiras et al. 2021).
    Face(FaceReading),
    /// Classic isotropic projection, T ignored: 7-point stencil.
    Isotropic,
}

impl Method {
    /// The face method under the default (normalized) reading.
    pub const FACE: Method = Method::Face(FaceReading::NORMALIZED);
    /// The face method read literally (mask ¼ of the 7-point stencil for T = I, tangential
    /// gradient divided by 2 as printed in eq. 3.13).
    pub const FACE_LITERAL: Method = Method::Face(FaceReading::LITERAL);
    pub const ALL_DEFAULT: [Method; 4] = [Method::FaceEdge, Method::FacesOnly, Method::FACE, Method::Isotropic];

    /// Whether the method's operators have edge points ([`Method::layout`]: what a velocity
    /// stores for it).
    pub fn uses_edges(self) -> bool {
        matches!(self, Method::FaceEdge | Method::FaceEdgeCorner)
    }
    /// Whether the method's operators have corner points.
    pub fn uses_corners(self) -> bool {
        matches!(self, Method::FaceEdgeCorner)
    }
    /// The velocity points the method stores and projects.
    pub fn layout(self) -> tflip_grid::Layout {
        match self {
            Method::FaceEdgeCorner => tflip_grid::Layout::FacesEdgesCorners,
            Method::FaceEdge => tflip_grid::Layout::FacesEdges,
            _ => tflip_grid::Layout::Faces,
        }
    }
    /// Whether the assembled matrix equals divergence ∘ T-gradient (so a converged solve
    /// leaves the method's own divergence at solver tolerance).
    pub fn is_consistent(self) -> bool {
        match self {
            Method::Face(_) => false,
            Method::FaceEdge | Method::FaceEdgeCorner | Method::FacesOnly | Method::Isotropic => true,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Method::FaceEdge => "face-edge",
            Method::FaceEdgeCorner => "face-edge-corner",
            Method::FacesOnly => "faces-only",
            Method::Face(r) if r == FaceReading::NORMALIZED => "face",
            Method::Face(r) if r == FaceReading::LITERAL => "face-literal",
            Method::Face(_) => "face-custom",
            Method::Isotropic => "isotropic",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Method {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "face-edge" => Method::FaceEdge,
            "face-edge-corner" => Method::FaceEdgeCorner,
            "faces-only" => Method::FacesOnly,
            "face" => Method::FACE,
            "face-literal" => Method::FACE_LITERAL,
            "isotropic" => Method::Isotropic,
            _ => {
                return Err(format!(
                    "unknown projection method '{s}' (expected face-edge, face-edge-corner, faces-only, face, face-literal or isotropic)"
                ))
            }
        })
    }
}

/// How to read the two ambiguous places of chapter 3 (docs/deviations.md, D1 and D2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FaceReading {
    pub mask_scale: MaskScale,
    pub tangential: TangentialAverage,
}

impl FaceReading {
    /// ×4 mask and the mean of the two central differences: T = I gives the 7-point
    /// classical projection, as the thesis claims.
    pub const NORMALIZED: FaceReading = FaceReading { mask_scale: MaskScale::Classical, tangential: TangentialAverage::Mean };
    /// The equations exactly as printed.
    pub const LITERAL: FaceReading = FaceReading { mask_scale: MaskScale::Literal, tangential: TangentialAverage::HalfSum };
}

/// Scale of the Φ-mapped face mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MaskScale {
    /// Multiply by 4, so that T = I gives the 7-point Laplacian (centre −6/h²).
    Classical,
    /// As printed: T = I gives centre −1.5/h², one quarter of the 7-point Laplacian.
    Literal,
}

/// Divisor of the tangential components of the face gradient (eq. 3.13).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TangentialAverage {
    /// Sum of the two incident cells' central differences over 4h (the mean; as in eq. 4.2).
    Mean,
    /// Over 2h, as printed in eq. 3.13: twice the mean.
    HalfSum,
}
